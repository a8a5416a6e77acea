//! Pictures of Cart-Pole and Acrobot states (feature `render`): the scenes Gymnasium's
//! `render_mode="rgb_array"` draws, with the same layout, sizes and colours, rasterised by
//! tiny-skia (anti-aliased, so edge pixels differ from pygame's; the geometry is the same).
//!
//! - Cart-Pole: Gymnasium's 600 × 400 scene. The track is `2 · x_threshold` wide across the
//!   picture; the cart (50 × 30, black) sits with its top 100 px above the bottom edge; the
//!   pole (10 px wide, `2 · length` long in track units, tan) turns about the axle (a blue disc
//!   a quarter of the cart's height above its top), straight up at θ = 0 and leaning right
//!   for θ > 0.
//! - Acrobot: Gymnasium's 500 × 500 scene, the pivot at the centre, the scale such that both
//!   links and 0.2 of margin reach each edge; the links are cyan bars 0.2 thick, the joints
//!   yellow discs, the goal height (1 above the pivot: the episode ends when the tip passes it) a
//!   black line.
//!
//! Any other size scales the same scene. [`Frame`] holds the picture as RGB bytes, row-major
//! from the top-left pixel, as a `(height, width, 3)` `uint8` array in Python.

use crate::{AcrobotConfig, CartPoleConfig, EnvError};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// Gymnasium's Cart-Pole picture size.
pub const CARTPOLE_SIZE: (u32, u32) = (600, 400);
/// Gymnasium's Acrobot picture size.
pub const ACROBOT_SIZE: (u32, u32) = (500, 500);
/// The largest width or height drawn (a 4K picture's width).
pub const MAX_SIDE: u32 = 4096;

/// A picture: `width × height` pixels, 3 bytes (R, G, B) each, row-major from the top left.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

/// A canvas in the scene's own coordinates (Gymnasium's: origin at the bottom left, y up),
/// mapped onto the picture.
struct Canvas {
    pixmap: Pixmap,
    transform: Transform,
}

impl Canvas {
    fn new(width: u32, height: u32, scene: (u32, u32)) -> Result<Self, EnvError> {
        if !(1..=MAX_SIDE).contains(&width) || !(1..=MAX_SIDE).contains(&height) {
            return Err(EnvError::Invalid(format!(
                "a picture of {width} x {height} pixels: width and height must be 1 to {MAX_SIDE}"
            )));
        }
        let mut pixmap = Pixmap::new(width, height)
            .ok_or_else(|| EnvError::Invalid("cannot allocate the picture".into()))?;
        pixmap.fill(Color::WHITE);
        let sx = width as f32 / scene.0 as f32;
        let sy = height as f32 / scene.1 as f32;
        // y up in the scene, down in the picture (Gymnasium flips its surface the same way).
        let transform = Transform::from_row(sx, 0.0, 0.0, -sy, 0.0, height as f32);
        Ok(Canvas { pixmap, transform })
    }

    fn paint(rgb: [u8; 3]) -> Paint<'static> {
        let mut paint = Paint::default();
        paint.set_color_rgba8(rgb[0], rgb[1], rgb[2], 255);
        paint.anti_alias = true;
        paint
    }

    /// A filled polygon through `points`.
    fn polygon(&mut self, points: &[(f64, f64)], rgb: [u8; 3]) {
        let mut pb = PathBuilder::new();
        for (k, &(x, y)) in points.iter().enumerate() {
            if k == 0 {
                pb.move_to(x as f32, y as f32);
            } else {
                pb.line_to(x as f32, y as f32);
            }
        }
        pb.close();
        self.fill(pb.finish(), rgb);
    }

    /// A filled disc.
    fn disc(&mut self, (x, y): (f64, f64), radius: f64, rgb: [u8; 3]) {
        self.fill(
            PathBuilder::from_circle(x as f32, y as f32, radius as f32),
            rgb,
        );
    }

    /// `path` filled (nothing where the path is degenerate: `None`).
    fn fill(&mut self, path: Option<tiny_skia::Path>, rgb: [u8; 3]) {
        if let Some(path) = path {
            self.pixmap.fill_path(
                &path,
                &Self::paint(rgb),
                FillRule::Winding,
                self.transform,
                None,
            );
        }
    }

    /// A line one scene pixel wide.
    fn line(&mut self, from: (f64, f64), to: (f64, f64), rgb: [u8; 3]) {
        let mut pb = PathBuilder::new();
        pb.move_to(from.0 as f32, from.1 as f32);
        pb.line_to(to.0 as f32, to.1 as f32);
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width: 1.0,
                ..Stroke::default()
            };
            self.pixmap
                .stroke_path(&path, &Self::paint(rgb), &stroke, self.transform, None);
        }
    }

    fn finish(self) -> Frame {
        let (width, height) = (self.pixmap.width(), self.pixmap.height());
        // Every pixel is opaque (a white background), so premultiplied RGBA is RGBA.
        let rgb = self
            .pixmap
            .data()
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        Frame { width, height, rgb }
    }
}

/// `(x, y)` turned by `angle` radians counter-clockwise, then moved by `by`.
fn turned((x, y): (f64, f64), angle: f64, by: (f64, f64)) -> (f64, f64) {
    let (s, c) = angle.sin_cos();
    (x * c - y * s + by.0, x * s + y * c + by.1)
}

/// The state values a picture needs, refusing a state of another length or not finite.
fn state4(state: &[f64]) -> Result<[f64; 4], EnvError> {
    let s: [f64; 4] = state.try_into().map_err(|_| EnvError::StateLength {
        got: state.len(),
        expected: 4,
    })?;
    if s.iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err(EnvError::Invalid(format!(
            "cannot draw the state {s:?}: its values must be finite"
        )))
    }
}

/// Cart-Pole at `state` (x, ẋ, θ, θ̇) under `config`'s track width and pole length, as a
/// `width × height` picture (Gymnasium's is [`CARTPOLE_SIZE`]).
pub fn cartpole(
    config: &CartPoleConfig,
    state: &[f64],
    width: u32,
    height: u32,
) -> Result<Frame, EnvError> {
    let [x, _, theta, _] = state4(state)?;
    let (w, _) = CARTPOLE_SIZE;
    let mut canvas = Canvas::new(width, height, CARTPOLE_SIZE)?;
    let scale = f64::from(w) / (2.0 * config.x_threshold);
    let (pole_width, pole_len) = (10.0, scale * 2.0 * config.length);
    let (cart_width, cart_height) = (50.0, 30.0);
    let axle_offset = cart_height / 4.0;
    let cart_x = x * scale + f64::from(w) / 2.0;
    let cart_y = 100.0;
    canvas.line((0.0, cart_y), (f64::from(w), cart_y), [0, 0, 0]);
    let (l, r, t, b) = (
        -cart_width / 2.0,
        cart_width / 2.0,
        cart_height / 2.0,
        -cart_height / 2.0,
    );
    let cart: Vec<_> = [(l, b), (l, t), (r, t), (r, b)]
        .iter()
        .map(|&(px, py)| (px + cart_x, py + cart_y))
        .collect();
    canvas.polygon(&cart, [0, 0, 0]);
    let (l, r, t, b) = (
        -pole_width / 2.0,
        pole_width / 2.0,
        pole_len - pole_width / 2.0,
        -pole_width / 2.0,
    );
    let axle = (cart_x, cart_y + axle_offset);
    let pole: Vec<_> = [(l, b), (l, t), (r, t), (r, b)]
        .iter()
        .map(|&p| turned(p, -theta, axle))
        .collect();
    canvas.polygon(&pole, [202, 152, 101]);
    canvas.disc(axle, pole_width / 2.0, [129, 132, 203]);
    Ok(canvas.finish())
}

/// Acrobot at `state` (θ1, θ2, θ̇1, θ̇2) with `config`'s link lengths, as a `width × height`
/// picture (Gymnasium's is [`ACROBOT_SIZE`]).
pub fn acrobot(
    config: &AcrobotConfig,
    state: &[f64],
    width: u32,
    height: u32,
) -> Result<Frame, EnvError> {
    let [s0, s1, _, _] = state4(state)?;
    let side = f64::from(ACROBOT_SIZE.0);
    let mut canvas = Canvas::new(width, height, ACROBOT_SIZE)?;
    let (l1, l2) = (config.link_length_1, config.link_length_2);
    let bound = l1 + l2 + 0.2;
    let scale = side / (bound * 2.0);
    let offset = side / 2.0;
    // Gymnasium's joints: the pivot and the elbow, (x, y) = (l1·sin θ1, −l1·cos θ1).
    let p1 = (l1 * s0.sin() * scale, -l1 * s0.cos() * scale);
    let joints = [(0.0, 0.0), p1];
    let angles = [
        s0 - std::f64::consts::FRAC_PI_2,
        s0 + s1 - std::f64::consts::FRAC_PI_2,
    ];
    let lengths = [l1 * scale, l2 * scale];
    canvas.line(
        (-2.2 * scale + offset, scale + offset),
        (2.2 * scale + offset, scale + offset),
        [0, 0, 0],
    );
    for ((&(jx, jy), &angle), &len) in joints.iter().zip(&angles).zip(&lengths) {
        let at = (jx + offset, jy + offset);
        let (l, r, t, b) = (0.0, len, 0.1 * scale, -0.1 * scale);
        let bar: Vec<_> = [(l, b), (l, t), (r, t), (r, b)]
            .iter()
            .map(|&p| turned(p, angle, at))
            .collect();
        canvas.polygon(&bar, [0, 204, 204]);
        canvas.disc(at, 0.1 * scale, [204, 204, 0]);
    }
    Ok(canvas.finish())
}

/// The environment `spec` describes at `state`, `size` pixels (default Gymnasium's picture size
/// of that environment: [`CARTPOLE_SIZE`], [`ACROBOT_SIZE`]).
pub fn draw(
    spec: &crate::EnvSpec,
    state: &[f64],
    size: Option<(u32, u32)>,
) -> Result<Frame, EnvError> {
    let (w, h) = size.unwrap_or(default_size(spec.kind()));
    match spec {
        crate::EnvSpec::Cartpole(c) => cartpole(c, state, w, h),
        crate::EnvSpec::Acrobot(c) => acrobot(c, state, w, h),
    }
}

/// Gymnasium's picture size of environment `kind` ([`CARTPOLE_SIZE`], [`ACROBOT_SIZE`]).
pub fn default_size(kind: crate::EnvKind) -> (u32, u32) {
    match kind {
        crate::EnvKind::Cartpole => CARTPOLE_SIZE,
        crate::EnvKind::Acrobot => ACROBOT_SIZE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Acrobot, CartPole, Env, EnvSpec};

    fn pixel(f: &Frame, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * f.width + x) * 3) as usize;
        [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
    }

    #[test]
    fn the_cart_is_where_the_state_puts_it() {
        let c = CartPoleConfig::default();
        // x = 0: the cart (columns 275 to 325, rows 285 to 315: its middle is on the track,
        // 100 px from the bottom) is black below the track line (row 310); x = 1.2 moves it
        // by 1.2 · 600 / 4.8 = 150 px.
        let f = cartpole(&c, &[0.0, 0.0, 0.0, 0.0], 600, 400).unwrap();
        assert_eq!((f.width, f.height, f.rgb.len()), (600, 400, 600 * 400 * 3));
        assert_eq!(pixel(&f, 280, 310), [0, 0, 0]);
        assert_eq!(pixel(&f, 450, 310), [255, 255, 255]);
        let moved = cartpole(&c, &[1.2, 0.0, 0.0, 0.0], 600, 400).unwrap();
        assert_eq!(pixel(&moved, 450, 310), [0, 0, 0]);
        assert_eq!(pixel(&moved, 280, 310), [255, 255, 255]);
        // The upright pole: tan straight above the axle (rows above the cart), not beside it.
        assert_eq!(pixel(&f, 300, 200), [202, 152, 101]);
        // θ = 0.5 leans it right (the axle at (300, 292.5), the pole 125 px long along
        // (sin 0.5, −cos 0.5)): 80 px up it is at (338, 222), and row 200 is white above the axle.
        let leaning = cartpole(&c, &[0.0, 0.0, 0.5, 0.0], 600, 400).unwrap();
        assert_eq!(pixel(&leaning, 300, 200), [255, 255, 255]);
        assert_eq!(pixel(&leaning, 338, 222), [202, 152, 101]);
    }

    #[test]
    fn acrobot_hangs_down_at_rest_and_reaches_up_when_swung() {
        let c = AcrobotConfig::default();
        // At rest both links hang below the pivot (the centre, 250, 250).
        let f = acrobot(&c, &[0.0; 4], 500, 500).unwrap();
        assert_eq!(pixel(&f, 250, 400), [0, 204, 204]);
        assert_eq!(pixel(&f, 250, 100), [255, 255, 255]);
        // θ1 = π: the first link points up, the second (θ2 = 0) continues it.
        let up = acrobot(&c, &[std::f64::consts::PI, 0.0, 0.0, 0.0], 500, 500).unwrap();
        assert_eq!(pixel(&up, 250, 100), [0, 204, 204]);
        assert_eq!(pixel(&up, 250, 400), [255, 255, 255]);
        // The goal line, 1 above the pivot: row 250 − 500 / 4.4 ≈ 136.4 (anti-aliased: dark
        // there, white two rows away).
        assert!(pixel(&f, 20, 136)[0] < 64);
        assert_eq!(pixel(&f, 20, 139), [255, 255, 255]);
    }

    #[test]
    fn sizes_scale_the_scene_and_bad_ones_are_refused() {
        let spec = EnvSpec::paper_cartpole();
        let small = draw(&spec, &[0.0; 4], Some((300, 200))).unwrap();
        assert_eq!(pixel(&small, 140, 155), [0, 0, 0]);
        assert_eq!((draw(&spec, &[0.0; 4], None).unwrap().width), 600);
        assert_eq!(
            draw(&EnvSpec::paper_acrobot(), &[0.0; 4], None)
                .unwrap()
                .height,
            500
        );
        assert!(draw(&spec, &[0.0; 4], Some((0, 10))).is_err());
        assert!(draw(&spec, &[0.0; 4], Some((10, MAX_SIDE + 1))).is_err());
        assert!(draw(&spec, &[0.0; 3], None).is_err());
        assert!(draw(&spec, &[f64::NAN, 0.0, 0.0, 0.0], None).is_err());
        // The picture follows the environment's own state.
        let mut env = CartPole::new(CartPoleConfig::default());
        env.reset(Some(3));
        let a = draw(&spec, &env.state(), None).unwrap();
        for _ in 0..20 {
            env.step(1).unwrap();
        }
        assert_ne!(a, draw(&spec, &env.state(), None).unwrap());
        let mut acro = Acrobot::new(AcrobotConfig::default());
        acro.reset(Some(3));
        assert!(draw(&EnvSpec::paper_acrobot(), &acro.state(), None).is_ok());
    }
}
