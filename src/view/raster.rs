//! A small z-buffer rasteriser: flat-coloured triangles in screen space, nearest wins.

/// The darkest a lit face gets (ambient light), as an intensity out of 255.
pub const MIN_INTENSITY: u8 = 80;

/// An RGB image with a depth buffer.
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    depth: Vec<f32>,
}

/// A pixel rectangle: x0..x1, y0..y1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Canvas {
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Canvas {
        Canvas {
            width,
            height,
            rgb: background.repeat(width * height),
            depth: vec![f32::INFINITY; width * height],
        }
    }

    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    pub fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        let i = 3 * (y * self.width + x);
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    /// Fills the pixels whose centres lie inside the triangle `p` (x, y in pixels, z = depth,
    /// smaller is nearer), within `clip`, where it is nearer than what is there.
    pub fn triangle(&mut self, p: [[f32; 3]; 3], colour: [u8; 3], clip: Rect) {
        let [a, b, c] = p;
        let area = edge(a, b, c);
        if area == 0.0 || !area.is_finite() {
            return;
        }
        let xs = [a[0], b[0], c[0]];
        let ys = [a[1], b[1], c[1]];
        let lo = |v: [f32; 3], min: usize| {
            (v.iter().copied().fold(f32::INFINITY, f32::min) - 0.5)
                .ceil()
                .max(min as f32) as usize
        };
        let hi = |v: [f32; 3], max: usize| {
            ((v.iter().copied().fold(f32::NEG_INFINITY, f32::max) - 0.5).floor() + 1.0)
                .min(max as f32)
                .max(0.0) as usize
        };
        let (x0, x1) = (lo(xs, clip.x0), hi(xs, clip.x1));
        let (y0, y1) = (lo(ys, clip.y0), hi(ys, clip.y1));
        let inv = 1.0 / area;
        for y in y0..y1 {
            let py = y as f32 + 0.5;
            for x in x0..x1 {
                let q = [x as f32 + 0.5, py, 0.0];
                let (w0, w1, w2) = (
                    edge(b, c, q) * inv,
                    edge(c, a, q) * inv,
                    edge(a, b, q) * inv,
                );
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let i = y * self.width + x;
                if z < self.depth[i] {
                    self.depth[i] = z;
                    self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
                }
            }
        }
    }

    /// PNG bytes (8-bit RGB, no metadata, so equal images give equal files).
    pub fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Fast);
            // Writing into a Vec cannot fail for a well-formed header.
            if let Ok(mut w) = enc.write_header() {
                let _ = w.write_image_data(&self.rgb);
            }
        }
        out
    }
}

/// Twice the signed area of (a, b, c): which side of a→b the point c lies on.
fn edge(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> f32 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_triangle_wins_and_outside_stays_background() {
        let mut c = Canvas::new(10, 10, [255; 3]);
        let all = Rect {
            x0: 0,
            y0: 0,
            x1: 10,
            y1: 10,
        };
        // Two triangles covering the lower-left half, the red one nearer; drawn in both orders.
        c.triangle(
            [[0.0, 0.0, 1.0], [0.0, 10.0, 1.0], [10.0, 10.0, 1.0]],
            [0, 0, 255],
            all,
        );
        c.triangle(
            [[10.0, 10.0, 0.5], [0.0, 10.0, 0.5], [0.0, 0.0, 0.5]],
            [255, 0, 0],
            all,
        );
        c.triangle(
            [[0.0, 0.0, 0.9], [0.0, 10.0, 0.9], [10.0, 10.0, 0.9]],
            [0, 255, 0],
            all,
        );
        assert_eq!(c.pixel(1, 8), [255, 0, 0]);
        assert_eq!(c.pixel(8, 1), [255, 255, 255]);
        let clip = Rect {
            x0: 0,
            y0: 0,
            x1: 5,
            y1: 10,
        };
        let mut d = Canvas::new(10, 10, [255; 3]);
        d.triangle(
            [[0.0, 0.0, 1.0], [0.0, 10.0, 1.0], [10.0, 10.0, 1.0]],
            [0, 0, 255],
            clip,
        );
        assert_eq!((d.pixel(4, 9), d.pixel(6, 9)), ([0, 0, 255], [255; 3]));
    }
}
