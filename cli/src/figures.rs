//! The figures: frame time against particle count (the paper's Figure 4) and software
//! renders of the scene and its particles (the paper's Figure 5).
//!
//! Text is drawn with a font embedded in the program, so no system font is needed.

use crate::report::{FrameReport, PAPER_TABLE1};
use ab_glyph::{Font, FontRef, Glyph, PxScale, ScaleFont};
use glam::Vec3;
use image::{Rgb, RgbImage};
use pentagrid::scene::Scene;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};
use std::path::Path;
use std::sync::OnceLock;

/// The font family name the figures ask for (every family is drawn with the embedded font).
pub(crate) const FONT: &str = "sans-serif";

/// The embedded font (Ubuntu Light, shipped by `epaint_default_fonts`).
fn font() -> &'static FontRef<'static> {
    static FONT_REF: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT_REF.get_or_init(|| {
        FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)
            .expect("the embedded font is a valid TrueType file")
    })
}

/// A bitmap backend whose text is laid out and rasterised here, with the embedded font
/// (glyph bearings, kerning and anti-aliasing), so no system font is needed.
pub(crate) struct Canvas<'a> {
    inner: BitMapBackend<'a>,
}

impl<'a> Canvas<'a> {
    pub(crate) fn new(buf: &'a mut [u8], size: (u32, u32)) -> Canvas<'a> {
        Canvas {
            inner: BitMapBackend::with_buffer(buf, size),
        }
    }

    /// Glyphs of `text` at `size` pixels, on a baseline at y = 0, and the advance width.
    fn layout(text: &str, size: f32) -> (Vec<Glyph>, f32) {
        let f = font().as_scaled(PxScale::from(size));
        let mut pen = 0.0_f32;
        let mut prev = None;
        let mut glyphs = Vec::with_capacity(text.len());
        for c in text.chars() {
            let id = f.glyph_id(c);
            if let Some(p) = prev {
                pen += f.kern(p, id);
            }
            glyphs.push(id.with_scale_and_position(size, ab_glyph::point(pen, 0.0)));
            pen += f.h_advance(id);
            prev = Some(id);
        }
        (glyphs, pen)
    }

    /// Box height plotters lays text out with (its own estimate).
    fn box_height(size: f32) -> f32 {
        size / 1.24
    }
}

impl DrawingBackend for Canvas<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<St: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &St,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(a, b, s)
    }
    fn draw_rect<St: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &St,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(a, b, s, fill)
    }
    fn draw_path<St: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &St,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, s)
    }
    fn draw_circle<St: plotters_backend::BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &St,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<St: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &St,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let size = style.size() as f32;
        let (_, width) = Canvas::layout(text, size);
        Ok((width.ceil() as u32, Canvas::box_height(size).ceil() as u32))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let size = style.size() as f32;
        let (glyphs, width) = Canvas::layout(text, size);
        let height = Canvas::box_height(size);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -height / 2.0,
            VPos::Bottom => -height,
        };
        // Capitals centred in the layout box.
        let f = font().as_scaled(PxScale::from(size));
        let cap = f.ascent() * 0.72;
        let baseline = (height + cap) / 2.0;
        let transform = style.transform();
        let mut result = Ok(());
        for g in glyphs {
            let Some(outline) = font().outline_glyph(g) else {
                continue;
            };
            let bounds = outline.px_bounds();
            outline.draw(|x, y, coverage| {
                if coverage <= 0.0 || result.is_err() {
                    return;
                }
                let lx = (bounds.min.x + x as f32 + dx).round() as i32;
                let ly = (bounds.min.y + y as f32 + baseline + dy).round() as i32;
                let (tx, ty) = transform.transform(lx, ly);
                let c = BackendColor {
                    alpha: color.alpha * f64::from(coverage.min(1.0)),
                    rgb: color.rgb,
                };
                result = self.inner.draw_pixel((pos.0 + tx, pos.1 + ty), c);
            });
        }
        result
    }
}

/// An error while drawing or writing a figure.
#[derive(Debug)]
pub struct FigureError(String);

impl std::fmt::Display for FigureError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FigureError {}

pub(crate) fn err(e: impl std::fmt::Display) -> FigureError {
    FigureError(e.to_string())
}

pub(crate) fn save(path: &Path, width: u32, height: u32, buf: Vec<u8>) -> Result<(), FigureError> {
    let img = RgbImage::from_raw(width, height, buf)
        .ok_or_else(|| err("image buffer has the wrong size"))?;
    img.save(path)
        .map_err(|e| FigureError(format!("cannot write {}: {e}", path.display())))
}

/// Figure 4: time per frame against particle count, for the 5-D path and brute force.
/// Left panel: this run (milliseconds); right panel, when `with_paper` is set: the paper's
/// Table 1 (Pentium 166 MHz, seconds).
pub fn fig4(
    path: &Path,
    frames: &[FrameReport],
    title: &str,
    with_paper: bool,
) -> Result<(), FigureError> {
    fig4_methods(path, frames, None, title, with_paper)
}

/// [`fig4`] with a second run's 5-D times (`method`: its label and frames, e.g. the paper's
/// method beside the default settings) drawn in the same panel as the first's.
///
/// Errors: drawing or writing the file failed.
pub fn fig4_methods(
    path: &Path,
    frames: &[FrameReport],
    method: Option<(&str, &[FrameReport])>,
    title: &str,
    with_paper: bool,
) -> Result<(), FigureError> {
    let (w, h) = if with_paper {
        (1200u32, 520u32)
    } else {
        (720u32, 520u32)
    };
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = Canvas::new(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, (FONT, 22)).map_err(err)?;
        let panels = if with_paper {
            root.split_evenly((1, 2))
        } else {
            vec![root.clone()]
        };

        let ours_5d: Vec<(f64, f64)> = frames
            .iter()
            .map(|f| (f.particles as f64, f.time_5d_ms))
            .collect();
        let ours_bf: Vec<(f64, f64)> = frames
            .iter()
            .map(|f| (f.particles as f64, f.time_brute_ms))
            .collect();
        let extra: Option<(&str, Vec<(f64, f64)>)> = method.map(|(label, m)| {
            (
                label,
                m.iter()
                    .map(|f| (f.particles as f64, f.time_5d_ms))
                    .collect(),
            )
        });
        panel(
            &panels[0],
            "this run",
            "time per frame (ms)",
            &ours_5d,
            &ours_bf,
            extra.as_ref().map(|(l, v)| (*l, v.as_slice())),
        )?;
        if with_paper {
            let p5: Vec<(f64, f64)> = PAPER_TABLE1
                .iter()
                .map(|r| (r.particles as f64, r.time_5d_s))
                .collect();
            let pb: Vec<(f64, f64)> = PAPER_TABLE1
                .iter()
                .map(|r| (r.particles as f64, r.time_brute_s))
                .collect();
            panel(
                &panels[1],
                "the paper (Pentium 166 MHz)",
                "time per frame (s)",
                &p5,
                &pb,
                None,
            )?;
        }
        root.present().map_err(err)?;
    }
    save(path, w, h, buf)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    y_label: &str,
    five_d: &[(f64, f64)],
    brute: &[(f64, f64)],
    extra: Option<(&str, &[(f64, f64)])>,
) -> Result<(), FigureError>
where
    DB::ErrorType: 'static,
{
    let extra_points = extra.map_or(&[][..], |e| e.1);
    let x_max = five_d
        .iter()
        .chain(brute)
        .chain(extra_points)
        .map(|p| p.0)
        .fold(0.0, f64::max)
        .max(1.0)
        * 1.05;
    let y_max = five_d
        .iter()
        .chain(brute)
        .chain(extra_points)
        .map(|p| p.1)
        .fold(0.0, f64::max)
        .max(1e-6)
        * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("particles")
        .y_desc(y_label)
        .x_label_formatter(&|x| format!("{}k", (*x / 1000.0).round()))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(230, 110, 20);
    chart
        .draw_series(LineSeries::new(
            five_d.iter().copied(),
            blue.stroke_width(2),
        ))
        .map_err(err)?
        .label("with 5-D grid")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
    chart
        .draw_series(five_d.iter().map(|&p| Circle::new(p, 2, blue.filled())))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            brute.iter().copied(),
            orange.stroke_width(2),
        ))
        .map_err(err)?
        .label("brute force")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], orange.stroke_width(2)));
    chart
        .draw_series(brute.iter().map(|&p| Circle::new(p, 2, orange.filled())))
        .map_err(err)?;
    if let Some((label, points)) = extra {
        let purple = RGBColor(148, 103, 189);
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                purple.stroke_width(2),
            ))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], purple.stroke_width(2))
            });
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 2, purple.filled())))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at (the image centre).
    pub target: Vec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f32,
}

impl Camera {
    /// The fixed camera of the paper scene's renders.
    pub const PAPER: Camera = Camera {
        eye: Vec3::new(8.0, 9.0, 19.0),
        target: Vec3::new(0.0, 6.5, 0.0),
        fov_deg: 50.0,
    };

    /// A camera that sees the whole box `(min, max)` from the front, a little above.
    #[must_use]
    pub fn framing(min: Vec3, max: Vec3) -> Camera {
        let c = (min + max) * 0.5;
        let r = ((max - min) * 0.5).length().max(1.0e-3);
        let fov = 48.0_f32;
        let dist = r / (fov.to_radians() * 0.5).tan();
        let dir = Vec3::new(0.3, 0.25, 1.0).normalize();
        Camera {
            eye: c + dir * dist,
            target: c,
            fov_deg: fov,
        }
    }

    fn basis(&self) -> (Vec3, Vec3, Vec3) {
        let f = (self.target - self.eye).normalize_or(Vec3::NEG_Z);
        let up = if f.cross(Vec3::Y).length_squared() < 1e-6 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        let r = f.cross(up).normalize();
        let u = r.cross(f);
        (f, r, u)
    }
}

/// What a render shows.
#[derive(Debug, Clone, Copy)]
pub struct RenderInput<'a> {
    /// Particle positions.
    pub position: &'a [Vec3],
    /// Particles drawn as colliding (red).
    pub collided: &'a [usize],
    /// Particles drawn as missed collisions (yellow).
    pub missed: &'a [usize],
    /// Text at the top of the picture.
    pub caption: &'a str,
}

/// Figure 5: a ray-cast render of the scene's objects (shaded; upward-facing surfaces
/// checkered) with the particles as dots, colliding particles in red and missed ones in
/// yellow, from `camera`, `width` × `height` pixels.
#[must_use]
pub fn render<S: Scene + ?Sized>(
    scene: &S,
    camera: &Camera,
    width: u32,
    height: u32,
    input: &RenderInput<'_>,
) -> RgbImage {
    let (w, h) = (width.max(1), height.max(1));
    let (f, r, u) = camera.basis();
    let t = (camera.fov_deg.to_radians() * 0.5).tan();
    let aspect = w as f32 / h as f32;
    let light = Vec3::new(0.4, 1.0, 0.6).normalize();
    let palette = [
        Vec3::new(0.62, 0.66, 0.78),
        Vec3::new(0.70, 0.62, 0.50),
        Vec3::new(0.55, 0.70, 0.55),
        Vec3::new(0.75, 0.55, 0.60),
    ];
    let mut img = RgbImage::new(w, h);
    let mut depth = vec![f32::INFINITY; (w * h) as usize];
    let mut shade = vec![Vec3::ZERO; (w * h) as usize];
    for py in 0..h {
        for px in 0..w {
            let x = (2.0 * (px as f32 + 0.5) / w as f32 - 1.0) * t * aspect;
            let y = (1.0 - 2.0 * (py as f32 + 0.5) / h as f32) * t;
            // The ray's parameter is the depth along the view axis.
            let dir = f + r * x + u * y;
            let mut best: Option<(usize, pentagrid::shape::RayHit)> = None;
            for k in 0..scene.len() {
                if let Some(hit) = scene.cast_ray(k, camera.eye, dir, 1.0e4) {
                    if hit.toi > 0.0 && best.is_none_or(|(_, b)| hit.toi < b.toi) {
                        best = Some((k, hit));
                    }
                }
            }
            let i = (py * w + px) as usize;
            let c = match best {
                Some((k, hit)) => {
                    depth[i] = hit.toi;
                    let p = camera.eye + dir * hit.toi;
                    let mut base = palette[k % palette.len()];
                    if hit.normal.y > 0.95 {
                        let check = (p.x.floor() as i64 + p.z.floor() as i64).rem_euclid(2) == 0;
                        base *= if check { 1.0 } else { 0.85 };
                        // Fade the ground into the sky with distance.
                        let fog = (hit.toi / 120.0).clamp(0.0, 1.0);
                        base = base * (1.0 - fog) + sky(y) * fog;
                    }
                    let lambert = hit.normal.dot(light).max(0.0);
                    base * (0.35 + 0.65 * lambert)
                }
                None => sky(y),
            };
            shade[i] = c;
        }
    }
    // Particles: light smoke dots blended over the scene, hidden behind solids.
    let project = |p: Vec3| -> Option<(i64, i64, f32)> {
        let q = p - camera.eye;
        let z = q.dot(f);
        if z <= 1.0e-3 || !z.is_finite() {
            return None;
        }
        let x = q.dot(r) / (z * t * aspect);
        let y = q.dot(u) / (z * t);
        let px = ((x + 1.0) * 0.5 * w as f32).floor();
        let py = ((1.0 - y) * 0.5 * h as f32).floor();
        if px >= 0.0 && py >= 0.0 && px < w as f32 && py < h as f32 {
            Some((px as i64, py as i64, z))
        } else {
            None
        }
    };
    let smoke = Vec3::new(0.97, 0.97, 1.0);
    for &p in input.position {
        if let Some((px, py, z)) = project(p) {
            let i = (py as u32 * w + px as u32) as usize;
            if z < depth[i] {
                shade[i] = shade[i] * 0.6 + smoke * 0.4;
            }
        }
    }
    let mut dot = |p: Vec3, c: Vec3| {
        if let Some((px, py, z)) = project(p) {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (x, y) = (px + dx, py + dy);
                    if x >= 0 && y >= 0 && x < i64::from(w) && y < i64::from(h) {
                        let i = (y as u32 * w + x as u32) as usize;
                        if z <= depth[i] * 1.001 {
                            shade[i] = c;
                        }
                    }
                }
            }
        }
    };
    for &k in input.collided {
        if let Some(&p) = input.position.get(k) {
            dot(p, Vec3::new(0.85, 0.1, 0.1));
        }
    }
    for &k in input.missed {
        if let Some(&p) = input.position.get(k) {
            dot(p, Vec3::new(1.0, 0.85, 0.0));
        }
    }
    for (i, px) in img.pixels_mut().enumerate() {
        let c = shade[i].clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
        *px = Rgb([c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]);
    }
    caption(&mut img, input.caption);
    img
}

fn sky(y: f32) -> Vec3 {
    let a = (y * 0.5 + 0.5).clamp(0.0, 1.0);
    Vec3::new(0.80, 0.86, 0.93) * (1.0 - a) + Vec3::new(0.42, 0.58, 0.82) * a
}

/// Draws `text` at the top left of the image, on a light band, and a colour key.
fn caption(img: &mut RgbImage, text: &str) {
    let (w, h) = img.dimensions();
    let mut buf = std::mem::take(img).into_raw();
    {
        let root = Canvas::new(&mut buf, (w, h)).into_drawing_area();
        let _ = root.draw(&Rectangle::new(
            [(0, 0), (w as i32, 30)],
            WHITE.mix(0.75).filled(),
        ));
        let _ = root.draw(&Text::new(
            text.to_string(),
            (10, 6),
            (FONT, 18).into_font().color(&BLACK),
        ));
        let key_y = h as i32 - 26;
        let _ = root.draw(&Rectangle::new(
            [(0, key_y - 4), (w as i32, h as i32)],
            WHITE.mix(0.75).filled(),
        ));
        let mut x = 10;
        for (label, color) in [
            ("colliding this frame", RGBColor(217, 26, 26)),
            (
                "missed (culled, but the reference collided)",
                RGBColor(255, 217, 0),
            ),
        ] {
            let _ = root.draw(&Rectangle::new(
                [(x, key_y + 4), (x + 10, key_y + 14)],
                color.filled(),
            ));
            let _ = root.draw(&Text::new(
                label.to_string(),
                (x + 16, key_y + 1),
                (FONT, 15).into_font().color(&BLACK),
            ));
            x += 24 + 8 * label.len() as i32;
        }
        let _ = root.present();
    }
    if let Some(back) = RgbImage::from_raw(w, h, buf) {
        *img = back;
    }
}

/// [`render`] and write a PNG.
pub fn fig5<S: Scene + ?Sized>(
    path: &Path,
    scene: &S,
    camera: &Camera,
    input: &RenderInput<'_>,
) -> Result<(), FigureError> {
    render(scene, camera, 800, 600, input)
        .save(path)
        .map_err(|e| FigureError(format!("cannot write {}: {e}", path.display())))
}
