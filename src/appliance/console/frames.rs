//! The console's own thread: takes the newest scene frame from the feed, scales it to a
//! browser's size, draws what the pipeline saw and encodes a JPEG into a latest-value
//! channel. A browser that reads slowly misses frames; nothing here waits for it, and the
//! vision thread never waits for this.

use std::sync::Arc;

use anyhow::Result;
use bytes::Bytes;
use opencv::core::{Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use tokio::sync::watch;

use crate::contract::console_feed::{ConsoleFeed, SceneFrame};

/// Frames wider than this are scaled down before drawing: a phone needs no more.
const MAX_WIDTH: i32 = 960;
const JPEG_QUALITY: i32 = 70;

fn bgr(r: f64, g: f64, b: f64) -> Scalar {
    Scalar::new(b, g, r, 0.0)
}

fn pt(p: [f64; 2], s: f64) -> Point {
    Point::new((p[0] * s).round() as i32, (p[1] * s).round() as i32)
}

/// The annotated, scaled frame as JPEG bytes.
pub fn render(f: &SceneFrame) -> Result<Vec<u8>> {
    let w = f.image.cols();
    let h = f.image.rows();
    anyhow::ensure!(w > 0 && h > 0, "empty frame");
    let s = if w > MAX_WIDTH {
        f64::from(MAX_WIDTH) / f64::from(w)
    } else {
        1.0
    };
    let mut img = Mat::default();
    if s < 1.0 {
        let size = Size::new(MAX_WIDTH, (f64::from(h) * s).round() as i32);
        imgproc::resize(&f.image, &mut img, size, 0.0, 0.0, imgproc::INTER_LINEAR)?;
    } else {
        img = f.image.try_clone()?;
    }
    let line = imgproc::LINE_AA;
    let font = imgproc::FONT_HERSHEY_SIMPLEX;
    for (id, c) in &f.markers {
        let pts: Vector<Point> = c
            .iter()
            .map(|p| pt([p[0].into(), p[1].into()], s))
            .collect();
        imgproc::polylines(&mut img, &pts, true, bgr(0.0, 200.0, 255.0), 2, line, 0)?;
        imgproc::put_text(
            &mut img,
            &format!("#{id}"),
            pt([c[0][0].into(), c[0][1].into()], s),
            font,
            0.45,
            bgr(0.0, 200.0, 255.0),
            1,
            line,
            false,
        )?;
    }
    for z in &f.zones {
        let pts: Vector<Point> = z.polygon.iter().map(|p| pt(*p, s)).collect();
        // Saturated colours: the printed sheets are white.
        let colour = if z.active {
            bgr(0.0, 190.0, 40.0)
        } else if z.looked {
            bgr(255.0, 140.0, 0.0)
        } else {
            bgr(40.0, 90.0, 255.0)
        };
        imgproc::polylines(&mut img, &pts, true, colour, 2, line, 0)?;
        // The activation as a bar along the zone's top edge: its fill is a_b.
        let a = z.activation.clamp(0.0, 1.0);
        let (p0, p1) = (z.polygon[0], z.polygon[1]);
        let end = [p0[0] + (p1[0] - p0[0]) * a, p0[1] + (p1[1] - p0[1]) * a];
        if a > 0.0 {
            imgproc::line(&mut img, pt(p0, s), pt(end, s), colour, 6, line, 0)?;
        }
        let cx = z.polygon.iter().map(|p| p[0]).sum::<f64>() / 4.0;
        let cy = z.polygon.iter().map(|p| p[1]).sum::<f64>() / 4.0;
        // Centred under the zone's centre, clear of the printed symbol.
        let mut base = 0;
        let size = imgproc::get_text_size(&z.name, font, 0.45, 1, &mut base)?;
        let at = pt([cx, cy], s) + Point::new(-size.width / 2, size.height + 14);
        imgproc::put_text(
            &mut img,
            &z.name,
            at,
            font,
            0.45,
            bgr(0.0, 0.0, 0.0),
            3,
            line,
            false,
        )?;
        imgproc::put_text(&mut img, &z.name, at, font, 0.45, colour, 1, line, false)?;
    }
    if let Some(g) = f.gaze {
        imgproc::circle(&mut img, pt(g, s), 13, bgr(0.0, 0.0, 0.0), 5, line, 0)?;
        imgproc::circle(&mut img, pt(g, s), 12, bgr(255.0, 40.0, 40.0), 3, line, 0)?;
        imgproc::circle(&mut img, pt(g, s), 2, bgr(255.0, 40.0, 40.0), -1, line, 0)?;
    }
    let bottom = img.rows() - 10;
    imgproc::put_text(
        &mut img,
        &format!("t {:.1} s", f.t.as_micros() as f64 * 1e-6),
        Point::new(8, bottom),
        font,
        0.5,
        bgr(255.0, 255.0, 255.0),
        1,
        line,
        false,
    )?;
    let mut out = Vector::<u8>::new();
    let params = Vector::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, JPEG_QUALITY]);
    anyhow::ensure!(
        opencv::imgcodecs::imencode(".jpg", &img, &mut out, &params)?,
        "JPEG encoder refused the frame"
    );
    Ok(out.to_vec())
}

/// Encodes frames until `shutdown` turns true (a blocking thread of its own).
pub fn encode_loop(
    feed: Arc<ConsoleFeed>,
    out: watch::Sender<Bytes>,
    every: std::time::Duration,
    shutdown: watch::Receiver<bool>,
) {
    let mut warned = false;
    while !*shutdown.borrow() {
        std::thread::sleep(every);
        let Some(f) = feed.take() else { continue };
        match render(&f) {
            Ok(jpeg) => {
                out.send_replace(Bytes::from(jpeg));
            }
            Err(e) if !warned => {
                tracing::warn!("web console: frame not encoded: {e:#}");
                warned = true;
            }
            Err(_) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::console_feed::ZoneView;
    use dgui_rt::time::Instant;

    #[test]
    fn a_full_hd_frame_is_drawn_scaled_to_a_browser_and_encoded_as_jpeg() {
        let image =
            Mat::new_rows_cols_with_default(1080, 1920, opencv::core::CV_8UC3, Scalar::all(128.0))
                .unwrap();
        let f = SceneFrame {
            t: Instant::from_millis(1500),
            image,
            markers: vec![(
                3,
                [
                    [100.0, 100.0],
                    [200.0, 100.0],
                    [200.0, 200.0],
                    [100.0, 200.0],
                ],
            )],
            zones: vec![ZoneView {
                name: "up".into(),
                polygon: [
                    [400.0, 400.0],
                    [600.0, 400.0],
                    [600.0, 600.0],
                    [400.0, 600.0],
                ],
                activation: 0.5,
                active: false,
                looked: true,
            }],
            gaze: Some([500.0, 500.0]),
        };
        let jpeg = render(&f).unwrap();
        assert_eq!(&jpeg[..2], &[0xff, 0xd8]);
        let back = opencv::imgcodecs::imdecode(
            &Vector::from_slice(&jpeg),
            opencv::imgcodecs::IMREAD_COLOR,
        )
        .unwrap();
        assert_eq!((back.cols(), back.rows()), (MAX_WIDTH, 540));
        // The gaze ring (red) is drawn where the gaze is, scaled by one half.
        let px = back.at_2d::<opencv::core::Vec3b>(250, 250 + 12).unwrap();
        assert!(px[2] > 150 && px[1] < 120, "{px:?}");
    }
}
