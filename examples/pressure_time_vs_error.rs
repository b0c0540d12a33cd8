//! Error against wall time for the pressure backends.
//!
//! Problem: the 2D fluidized-bed box (61 × 85 nodes, 60 l × 84 l), a frozen settled bed
//! (φs ≈ 0.5 ± 0.05 below mid-height, 0.1 above, cut to 0.25), injection over the bottom row at the
//! paper's rate (12 l²/τ), `Pe = 2e-4`, open top, from `P = 0` to `T = 0.05 τ` (about the
//! time the pressure front needs to cross the bed). Error: `‖P(T) - P_ref(T)‖₂ / ‖P_ref(T)‖₂`
//! against the direct solver at tight step — Richardson-extrapolated backward Euler,
//! `2 P_{Δt/2} - P_{Δt}` with `Δt = 1e-5` (second order; the Crank–Nicolson points keep their clean
//! Δt² decay down to 1.6e-7, so the reference error is well below that). Wall time: the whole run
//! (factorisations included; the fields are frozen so each backend factors once per run; the
//! coupled cost per step, with fields changing every step, is in `benches/pressure_step.rs`).
//!
//! Writes `paper/pressure_time_vs_error.csv` and `paper/pressure_time_vs_error.png` (log-log,
//! one curve per backend, drawn with the `png` crate).

use grainflow::domain::Domain;
use grainflow::gas::{Gas, GasConfig, NodeRegion, SolverConfig, Source};
use grainflow::rng::Rng;
use grainflow::space::Vector;
use std::io::Write;
use std::time::Instant;

const HORIZON: f64 = 0.05;

struct Run {
    pressure: Vec<f64>,
    seconds: f64,
    iterations: usize,
    substeps: usize,
}

fn run(solver: SolverConfig, steps: usize) -> Run {
    let size = Vector::<2>::new(60.0, 84.0);
    let domain = Domain::new(size, [false, false]);
    let cfg =
        GasConfig { solver, injection: vec![Source::constant(NodeRegion::BottomRow, 12.0)], ..Default::default() };
    let mut gas = Gas::<2>::try_new(&domain, &cfg).unwrap();
    let mut rng = Rng::new(7);
    gas.set_solid_fraction(|x| if x[1] < 42.0 { 0.5 + 0.05 * (2.0 * rng.uniform() - 1.0) } else { 0.1 });
    let dt = HORIZON / steps as f64;
    let (mut iterations, mut substeps) = (0, 0);
    let start = Instant::now();
    for n in 0..steps {
        let s = gas.try_step(n as f64 * dt, dt).unwrap();
        iterations += s.iterations;
        substeps += s.substeps;
    }
    let seconds = start.elapsed().as_secs_f64();
    Run { pressure: gas.pressure().to_vec(), seconds, iterations, substeps }
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

fn main() -> std::io::Result<()> {
    eprintln!("reference (direct BE, Richardson 1e-5 / 5e-6)…");
    let coarse = run(SolverConfig::Direct { theta: 1.0 }, 5000);
    let fine = run(SolverConfig::Direct { theta: 1.0 }, 10000);
    let reference: Vec<f64> = fine.pressure.iter().zip(&coarse.pressure).map(|(f, c)| 2.0 * f - c).collect();
    eprintln!("reference self-check: ‖P_Δt/2 - P_ref‖/‖P_ref‖ = {:.2e}", rel(&fine.pressure, &reference));

    let steps_list = [5usize, 10, 20, 50, 100, 200, 500];
    let mut series: Vec<(&str, Vec<(f64, f64)>)> = Vec::new();
    let mut csv = String::from("backend,theta,dt,steps,wall_time_s,rel_error,pcg_iterations,explicit_substeps\n");
    let mut record = |name: &'static str, theta: f64, steps: usize, r: &Run, out: &mut Vec<(f64, f64)>| {
        let e = rel(&r.pressure, &reference);
        let dt = HORIZON / steps as f64;
        csv.push_str(&format!("{name},{theta},{dt:e},{steps},{:e},{e:e},{},{}\n", r.seconds, r.iterations, r.substeps));
        eprintln!(
            "{name:>12} θ={theta} dt={dt:.1e}: {:.3e} s, error {e:.3e}, iterations {}, substeps {}",
            r.seconds, r.iterations, r.substeps
        );
        out.push((r.seconds, e));
    };
    let mut explicit = Vec::new();
    for steps in [50usize, 500] {
        let r = run(SolverConfig::Explicit { max_substeps: 1_000_000 }, steps);
        record("explicit", 0.0, steps, &r, &mut explicit);
    }
    series.push(("EXPLICIT", explicit));
    for (name, label, theta, direct) in [
        ("implicit-BE", "IMPLICIT BE", 1.0, false),
        ("implicit-CN", "IMPLICIT CN", 0.5, false),
        ("direct-BE", "DIRECT BE", 1.0, true),
        ("direct-CN", "DIRECT CN", 0.5, true),
    ] {
        let mut pts = Vec::new();
        for &steps in &steps_list {
            let solver = if direct { SolverConfig::Direct { theta } } else { SolverConfig::implicit(theta, 1e-8) };
            let r = run(solver, steps);
            record(name, theta, steps, &r, &mut pts);
        }
        series.push((label, pts));
    }
    std::fs::create_dir_all("paper")?;
    std::fs::write("paper/pressure_time_vs_error.csv", csv)?;
    plot::write("paper/pressure_time_vs_error.png", &series, "WALL TIME S", "ERROR")?;
    eprintln!("wrote paper/pressure_time_vs_error.csv and .png");
    Ok(())
}

/// A minimal log-log line plot rasteriser (RGB, 3×5 bitmap font scaled ×3).
mod plot {
    use super::Write;

    const W: usize = 900;
    const H: usize = 640;
    const LEFT: usize = 110;
    const RIGHT: usize = 230;
    const TOP: usize = 30;
    const BOTTOM: usize = 80;
    const COLOURS: [[u8; 3]; 6] =
        [[214, 39, 40], [31, 119, 180], [23, 190, 207], [44, 160, 44], [140, 140, 0], [148, 103, 189]];

    struct Canvas {
        px: Vec<u8>,
    }

    impl Canvas {
        fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
            if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
                let i = 3 * (y as usize * W + x as usize);
                self.px[i..i + 3].copy_from_slice(&c);
            }
        }
        fn dot(&mut self, x: i64, y: i64, r: i64, c: [u8; 3]) {
            for dy in -r..=r {
                for dx in -r..=r {
                    self.set(x + dx, y + dy, c);
                }
            }
        }
        fn line(&mut self, a: (f64, f64), b: (f64, f64), r: i64, c: [u8; 3]) {
            let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
            for i in 0..=n {
                let t = i as f64 / n as f64;
                self.dot((a.0 + t * (b.0 - a.0)).round() as i64, (a.1 + t * (b.1 - a.1)).round() as i64, r, c);
            }
        }
        fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3]) {
            for (i, ch) in s.chars().enumerate() {
                let g = glyph(ch);
                for row in 0..5 {
                    for col in 0..3 {
                        if g >> (14 - (row * 3 + col)) & 1 == 1 {
                            for sy in 0..3 {
                                for sx in 0..3 {
                                    self.set(x + 12 * i as i64 + 3 * col + sx, y + 3 * row + sy, c);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    fn glyph(c: char) -> u16 {
        let rows: [u16; 5] = match c {
            '0' | 'O' => [7, 5, 5, 5, 7],
            '1' => [2, 6, 2, 2, 7],
            '2' => [7, 1, 7, 4, 7],
            '3' => [7, 1, 7, 1, 7],
            '4' => [5, 5, 7, 1, 1],
            '5' | 'S' => [7, 4, 7, 1, 7],
            '6' => [7, 4, 7, 5, 7],
            '7' => [7, 1, 1, 1, 1],
            '8' => [7, 5, 7, 5, 7],
            '9' => [7, 5, 7, 1, 7],
            '-' => [0, 0, 7, 0, 0],
            '.' => [0, 0, 0, 0, 2],
            'E' => [7, 4, 7, 4, 7],
            'X' => [5, 5, 2, 5, 5],
            'P' => [7, 5, 7, 4, 4],
            'L' => [4, 4, 4, 4, 7],
            'I' => [7, 2, 2, 2, 7],
            'C' => [7, 4, 4, 4, 7],
            'T' => [7, 2, 2, 2, 2],
            'M' => [5, 7, 7, 5, 5],
            'D' => [6, 5, 5, 5, 6],
            'R' => [6, 5, 6, 5, 5],
            'B' => [6, 5, 6, 5, 6],
            'N' => [5, 7, 7, 7, 5],
            'W' => [5, 5, 7, 7, 5],
            'A' => [7, 5, 7, 5, 5],
            _ => [0; 5],
        };
        rows.iter().fold(0, |acc, r| (acc << 3) | r)
    }

    pub fn write(path: &str, series: &[(&str, Vec<(f64, f64)>)], xlabel: &str, ylabel: &str) -> std::io::Result<()> {
        let all: Vec<(f64, f64)> =
            series.iter().flat_map(|s| s.1.iter().copied()).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in &all {
            x0 = x0.min(x.log10());
            x1 = x1.max(x.log10());
            y0 = y0.min(y.log10());
            y1 = y1.max(y.log10());
        }
        let (x0, x1, y0, y1) = (x0.floor(), x1.ceil(), y0.floor(), y1.ceil());
        let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
        let map = |x: f64, y: f64| {
            (LEFT as f64 + (x.log10() - x0) / (x1 - x0) * pw, TOP as f64 + (y1 - y.log10()) / (y1 - y0) * ph)
        };
        let mut c = Canvas { px: vec![255; 3 * W * H] };
        let grey = [220, 220, 220];
        let black = [0, 0, 0];
        for d in x0 as i64..=x1 as i64 {
            let (x, _) = map(10f64.powi(d as i32), 10f64.powf(y0));
            c.line((x, TOP as f64), (x, TOP as f64 + ph), 0, grey);
            c.text(x as i64 - 18, (TOP as f64 + ph) as i64 + 10, &format!("1E{d}"), black);
        }
        for d in y0 as i64..=y1 as i64 {
            let (_, y) = map(10f64.powf(x0), 10f64.powi(d as i32));
            c.line((LEFT as f64, y), (LEFT as f64 + pw, y), 0, grey);
            c.text(LEFT as i64 - 70, y as i64 - 7, &format!("1E{d}"), black);
        }
        let (l, t, r, b) = (LEFT as f64, TOP as f64, LEFT as f64 + pw, TOP as f64 + ph);
        for (a, z) in [((l, t), (r, t)), ((r, t), (r, b)), ((r, b), (l, b)), ((l, b), (l, t))] {
            c.line(a, z, 0, black);
        }
        c.text((LEFT as f64 + pw / 2.0) as i64 - 60, H as i64 - 35, xlabel, black);
        c.text(10, TOP as i64 - 22, ylabel, black);
        for (i, (name, pts)) in series.iter().enumerate() {
            let col = COLOURS[i % COLOURS.len()];
            let pts: Vec<(f64, f64)> = pts.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).map(|&(x, y)| map(x, y)).collect();
            for w in pts.windows(2) {
                c.line(w[0], w[1], 1, col);
            }
            for p in &pts {
                c.dot(p.0.round() as i64, p.1.round() as i64, 4, col);
            }
            let ly = TOP as f64 + 20.0 + 30.0 * i as f64;
            c.line((r + 15.0, ly + 7.0), (r + 45.0, ly + 7.0), 1, col);
            c.dot((r + 30.0) as i64, (ly + 7.0) as i64, 4, col);
            c.text((r + 55.0) as i64, ly as i64, name, black);
        }
        let file = std::fs::File::create(path)?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), W as u32, H as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&c.px).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)?;
        std::io::stdout().flush()
    }
}
