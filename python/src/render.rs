//! `render_mode="rgb_array"`: a 2-D domain's map (walls, obstacles, objects, as `pearl map`
//! draws them, from the `envs` crate's own geometry) with the agent at its observation.
//! Soccer has no map.

use envs::any::{AnyEnv, Domain};
use envs::{office, transport};
use pearl_core::env::Env;
use plotters::prelude::*;

/// Whether `domain` has a map to draw.
pub fn has_map(domain: Domain) -> bool {
    matches!(domain, Domain::Office | Domain::Transport | Domain::Pinball)
}

/// The map of `env` with the agent at `obs` (the first two values its position; none drawn
/// before the first reset), `width × height` RGB bytes, row-major.
///
/// # Errors
/// A message for a domain without a map, or a drawing failure.
pub fn draw(env: &AnyEnv, obs: &[f64], width: u32, height: u32) -> Result<Vec<u8>, String> {
    let domain = env.domain();
    if !has_map(domain) {
        return Err(format!(
            "render: {} has no map to draw (render_mode=\"rgb_array\" is for Office, Transport and Pinball)",
            env.id()
        ));
    }
    let vars = env.observation_space().vars();
    let (x0, x1, y0, y1) = match vars {
        [a, b, ..] => (a.low, a.high, b.low, b.high),
        _ => return Err("render: the domain has fewer than two state variables".into()),
    };
    let (w, h) = (f64::from(width), f64::from(height));
    let px = |x: f64, y: f64| -> (i32, i32) {
        (
            ((x - x0) / (x1 - x0) * w) as i32,
            ((y - y0) / (y1 - y0) * h) as i32,
        )
    };
    let scale = w / (x1 - x0);
    let mut buf = vec![0u8; (width as usize) * (height as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let e = |err: DrawingAreaErrorKind<_>| format!("render: {err}");
        root.fill(&WHITE).map_err(e)?;
        // Transport's map is that of the city the agent is in.
        let city = obs.get(3).map_or(0, |c| *c as u8);
        let walls: &[envs::geom::Rect] = match domain {
            Domain::Office => office::walls(),
            Domain::Transport => transport::walls(city),
            _ => &[],
        };
        for r in walls {
            root.draw(&Rectangle::new(
                [px(r.x0, r.y0), px(r.x1, r.y1)],
                BLACK.filled(),
            ))
            .map_err(e)?;
        }
        let mut objects: Vec<([f64; 2], RGBColor)> = Vec::new();
        let mut agent_radius = 6;
        match env {
            AnyEnv::Office(_) => {
                objects.push((office::COFFEE, RGBColor(120, 60, 0)));
                objects.push((office::MAIL, RGBColor(0, 90, 160)));
                objects.push((office::OFFICE, RGBColor(200, 0, 0)));
            }
            AnyEnv::Transport(_) => {
                for a in transport::airports(city) {
                    objects.push((*a, RGBColor(90, 0, 140)));
                }
                if city == transport::PACKAGE_CITY {
                    objects.push((transport::PACKAGE, RGBColor(0, 90, 200)));
                }
                if city == transport::DESTINATION_CITY {
                    objects.push((transport::DESTINATION, RGBColor(200, 0, 0)));
                }
            }
            AnyEnv::Pinball(p) => {
                for poly in p.polygons() {
                    let pts: Vec<(i32, i32)> =
                        poly.vertices().iter().map(|v| px(v[0], v[1])).collect();
                    root.draw(&Polygon::new(pts, BLACK.mix(0.85).filled()))
                        .map_err(e)?;
                }
                let (tx, ty, tr) = p.target();
                root.draw(&Circle::new(
                    px(tx, ty),
                    ((tr * scale) as i32).max(4),
                    RGBColor(220, 0, 0).filled(),
                ))
                .map_err(e)?;
                agent_radius = ((p.ball_radius() * scale) as i32).max(3);
            }
            AnyEnv::Soccer(_) => {}
        }
        for (p, colour) in &objects {
            root.draw(&Circle::new(px(p[0], p[1]), 7, colour.filled()))
                .map_err(e)?;
        }
        if let [x, y, ..] = obs {
            root.draw(&Circle::new(
                px(*x, *y),
                agent_radius,
                RGBColor(0, 160, 0).filled(),
            ))
            .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    Ok(buf)
}
