//! Plain image buffers shared by the pipeline, the stereo matcher and the renderer.

/// Interleaved 8-bit RGB, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl RgbImage {
    /// The pixel at column `u`, row `v`; `None` outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> Option<[u8; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = 3 * (v as usize * self.width as usize + u as usize);
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A pixel rectangle: columns `x..x+w`, rows `y..y+h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl Window {
    /// The tightest window around the `true` entries of a row-major mask.
    pub fn bounding(mask: &[bool], width: u32) -> Option<Window> {
        let width = width as usize;
        if width == 0 {
            return None;
        }
        let mut bounds: Option<(usize, usize, usize, usize)> = None;
        for (i, _) in mask.iter().enumerate().filter(|(_, &m)| m) {
            let (u, v) = (i % width, i / width);
            bounds = Some(match bounds {
                None => (u, v, u, v),
                Some((u0, v0, u1, v1)) => (u0.min(u), v0.min(v), u1.max(u), v1.max(v)),
            });
        }
        bounds.map(|(u0, v0, u1, v1)| Window {
            x: u0 as u32,
            y: v0 as u32,
            w: (u1 - u0 + 1) as u32,
            h: (v1 - v0 + 1) as u32,
        })
    }

    pub fn contains(&self, u: u32, v: u32) -> bool {
        (self.x..self.x + self.w).contains(&u) && (self.y..self.y + self.h).contains(&v)
    }

    /// The window's centre in pixel coordinates (pixel centres are integers).
    pub fn centre(&self) -> (f64, f64) {
        (
            f64::from(self.x) + (f64::from(self.w) - 1.0) / 2.0,
            f64::from(self.y) + (f64::from(self.h) - 1.0) / 2.0,
        )
    }

    /// Error unless the window is non-empty and inside a `width × height` image.
    pub fn validate(&self, width: u32, height: u32) -> super::Result<()> {
        if self.w == 0 || self.h == 0 {
            return Err(super::VisionError::invalid("window", "w and h must be ≥ 1"));
        }
        let inside = u64::from(self.x) + u64::from(self.w) <= u64::from(width)
            && u64::from(self.y) + u64::from(self.h) <= u64::from(height);
        if !inside {
            return Err(super::VisionError::invalid(
                "window",
                format!(
                    "({}, {}, {}×{}) is not inside the {width}×{height} image",
                    self.x, self.y, self.w, self.h
                ),
            ));
        }
        Ok(())
    }
}
