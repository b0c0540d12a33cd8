//! A CSV table with a header row, read back for figures (`--plot-only` in the examples) and
//! tests: columns by name, numbers parsed where they parse.

use std::path::Path;

/// A CSV file: header names and rows of fields (no quoting: the project's CSVs have none).
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Fields per row.
    pub rows: Vec<Vec<String>>,
}

/// A table that cannot be read, or lacks a column.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file cannot be read.
    #[error("cannot read {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// No column of that name.
    #[error("no column `{column}` (columns: {columns})")]
    NoColumn {
        /// The name asked for.
        column: String,
        /// The columns there are.
        columns: String,
    },
}

impl Table {
    /// Parse CSV text.
    pub fn parse(text: &str) -> Table {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let split = |l: &str| l.split(',').map(|f| f.trim().to_string()).collect::<Vec<_>>();
        let header = lines.next().map(split).unwrap_or_default();
        Table { header, rows: lines.map(split).collect() }
    }

    /// Read a CSV file.
    pub fn read(path: &Path) -> Result<Table, TableError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| TableError::Io { path: path.display().to_string(), reason: e.to_string() })?;
        Ok(Table::parse(&text))
    }

    /// The index of column `name`.
    pub fn index(&self, name: &str) -> Result<usize, TableError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| TableError::NoColumn { column: name.into(), columns: self.header.join(", ") })
    }

    /// Column `name` as numbers (NaN where a field is empty or not a number).
    pub fn column(&self, name: &str) -> Result<Vec<f64>, TableError> {
        let i = self.index(name)?;
        Ok(self.rows.iter().map(|r| r.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)).collect())
    }

    /// Column `name` as text.
    pub fn text(&self, name: &str) -> Result<Vec<&str>, TableError> {
        let i = self.index(name)?;
        Ok(self.rows.iter().map(|r| r.get(i).map(String::as_str).unwrap_or("")).collect())
    }
}
