//! `loss.png` of `umr train`: the total loss per step on a log scale, as a small RGB PNG drawn
//! pixel by pixel (no plotting dependency): a light background, grid lines at each power of
//! ten, every step's loss in a light colour and its moving average over [`SMOOTHING`] steps
//! in a dark one.

/// Plot size in pixels.
const WIDTH: usize = 640;
/// See [`WIDTH`].
const HEIGHT: usize = 320;

/// Steps of the moving average.
pub const SMOOTHING: usize = 25;

/// The PNG bytes of the plot of `losses` (non-finite and non-positive values are skipped).
#[must_use]
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss
)]
pub fn loss_png(losses: &[f32]) -> Vec<u8> {
    let mut pixels = vec![250u8; WIDTH * HEIGHT * 3];
    let logs: Vec<(usize, f64)> = losses
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite() && **v > 0.0)
        .map(|(i, v)| (i, f64::from(*v).log10()))
        .collect();
    let (low, high) = logs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, v)| {
            (a.min(*v), b.max(*v))
        });
    let (low, high) = if low.is_finite() {
        (low.floor(), high.ceil().max(low.floor() + 1.0))
    } else {
        (0.0, 1.0)
    };
    let mut set = |x: usize, y: usize, colour: [u8; 3]| {
        if x < WIDTH && y < HEIGHT {
            pixels[(y * WIDTH + x) * 3..(y * WIDTH + x) * 3 + 3].copy_from_slice(&colour);
        }
    };
    let row = |v: f64| ((high - v) / (high - low) * (HEIGHT - 1) as f64).round() as usize;
    let mut decade = low;
    while decade <= high {
        let y = row(decade);
        for x in 0..WIDTH {
            set(x, y, [210, 210, 210]);
        }
        decade += 1.0;
    }
    let steps = losses.len().max(2) - 1;
    let smoothed: Vec<(usize, f64)> = (0..logs.len())
        .map(|k| {
            let window = &logs[k.saturating_sub(SMOOTHING - 1)..=k];
            (
                logs[k].0,
                window.iter().map(|(_, v)| v).sum::<f64>() / window.len() as f64,
            )
        })
        .collect();
    for (series, colour) in [(&logs, [170, 195, 230]), (&smoothed, [20, 70, 160])] {
        let mut previous: Option<(usize, usize)> = None;
        for &(i, v) in series {
            let point = (i * (WIDTH - 1) / steps, row(v));
            let (x0, y0) = previous.unwrap_or(point);
            // A straight segment from the previous point, one pixel per column or row.
            let length = x0.abs_diff(point.0).max(y0.abs_diff(point.1)).max(1);
            for s in 0..=length {
                let f = s as f64 / length as f64;
                let x = x0 as f64 + f * (point.0 as f64 - x0 as f64);
                let y = y0 as f64 + f * (point.1 as f64 - y0 as f64);
                set(x.round() as usize, y.round() as usize, colour);
            }
            previous = Some(point);
        }
    }
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, WIDTH as u32, HEIGHT as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        if let Ok(mut writer) = encoder.write_header() {
            let _ = writer.write_image_data(&pixels);
        }
    }
    out
}
