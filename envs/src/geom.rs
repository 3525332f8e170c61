//! Exact 2-D geometry for the grid-world domains (Office and Multi-city Transport).
//!
//! The reference implementation tests collisions with shapely (GEOS). Every wall of
//! `office.cfg` and `city{1,2,3}.cfg` is an axis-aligned rectangle, so the three predicates the
//! domains need reduce to a few comparisons:
//!
//! - [`Rect::contains_strict`]: shapely `Polygon.contains(Point)` (interior only);
//! - [`Rect::intersects_segment`]: shapely `intersects(LineString, Polygon)`, boundary included
//!   (a zero-length segment is a point in the closed rectangle, as shapely treats it);
//! - [`Buffer::intersects_rect`]: shapely `Point.buffer(r).intersects(Polygon)`, the end-point
//!   "disc" of Transport.
//!
//! Coordinates are `[s0, s1]`, the domains' state order (s0 is shapely's x).
//!
//! ## The Transport disc is the reference's 64-gon, not an exact disc
//!
//! shapely's `Point.buffer(0.03)` (default `quad_segs = 16`) is a 64-sided polygon inscribed
//! in the circle: GEOS's `OffsetSegmentGenerator::createCircle` places vertex `i` at
//! `c + r·(cos θᵢ, sin θᵢ)` with `θᵢ = −i·(2π/64)`. [`Buffer`] builds the same vertex offsets
//! (with libm's `cos`/`sin`; a test checks them bit for bit against shapely's coordinates) and
//! tests the polygon itself. The exact disc would differ only in slivers at most
//! `0.03·(1 − cos(π/64)) ≈ 3.6e-5` wide near rectangle corners; the polygon was chosen because
//! it reproduces the reference's verdicts there too (the fixture
//! `tests/fixtures/transport_collisions.csv` contains such end points: the port agrees with
//! the reference on all 4500 rows, an exact disc would disagree on 67), at the cost of a
//! separating-axis test over 64 edges, run only for the rare rectangles whose bounding box
//! overlaps the polygon's.
//!
//! ## Exactness
//!
//! Bounding-box and vertex-in-rectangle tests are exact comparisons of the same `f64` values
//! GEOS compares, so every verdict on an axis-parallel segment (all Office and Transport moves)
//! and every face contact of the 64-gon is exact. Only the edge tests of the 64-gon near a
//! rectangle corner use `f64` cross products (GEOS uses exact orientation predicates there);
//! they can disagree only when a corner lies within ~1e-17 of a polygon edge.

use pearl_core::math;

/// A closed axis-aligned rectangle `[x0, x1] × [y0, y1]` (x is s0, y is s1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Lower s0 bound.
    pub x0: f64,
    /// Upper s0 bound.
    pub x1: f64,
    /// Lower s1 bound.
    pub y0: f64,
    /// Upper s1 bound.
    pub y1: f64,
}

impl Rect {
    /// The rectangle `[x0, x1] × [y0, y1]` (s0-range × s1-range, as docs/domains.md lists walls).
    pub const fn new(x0: f64, x1: f64, y0: f64, y1: f64) -> Self {
        Rect { x0, x1, y0, y1 }
    }

    /// `p` lies strictly inside (shapely `Polygon.contains(Point)`: the boundary does not count).
    #[inline]
    pub fn contains_strict(&self, p: [f64; 2]) -> bool {
        self.x0 < p[0] && p[0] < self.x1 && self.y0 < p[1] && p[1] < self.y1
    }

    /// `p` lies in the closed rectangle (boundary included).
    #[inline]
    pub fn contains_closed(&self, p: [f64; 2]) -> bool {
        self.x0 <= p[0] && p[0] <= self.x1 && self.y0 <= p[1] && p[1] <= self.y1
    }

    /// The four corners, counter-clockwise in the (s0, s1) axes.
    #[inline]
    pub fn corners(&self) -> [[f64; 2]; 4] {
        [
            [self.x0, self.y0],
            [self.x1, self.y0],
            [self.x1, self.y1],
            [self.x0, self.y1],
        ]
    }

    /// The closed segment `a`–`b` touches the closed rectangle (shapely
    /// `intersects(LineString([a, b]), polygon)`, boundary included).
    ///
    /// Separating-axis test: the segment and the rectangle are disjoint iff their bounding
    /// boxes are strictly apart, or all four corners lie strictly on one side of the segment's
    /// line. Exact for axis-parallel and zero-length segments.
    #[inline]
    pub fn intersects_segment(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (lo_x, hi_x) = min_max(a[0], b[0]);
        let (lo_y, hi_y) = min_max(a[1], b[1]);
        if hi_x < self.x0 || lo_x > self.x1 || hi_y < self.y0 || lo_y > self.y1 {
            return false;
        }
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let mut pos = 0;
        let mut neg = 0;
        for c in self.corners() {
            let side = dx * (c[1] - a[1]) - dy * (c[0] - a[0]);
            if side > 0.0 {
                pos += 1;
            } else if side < 0.0 {
                neg += 1;
            }
        }
        pos != 4 && neg != 4
    }
}

#[inline]
fn min_max(a: f64, b: f64) -> (f64, f64) {
    if a <= b { (a, b) } else { (b, a) }
}

/// Number of vertices of shapely's default point buffer (`quad_segs = 16`, 4 quadrants).
pub const BUFFER_VERTICES: usize = 64;

/// The polygonal disc shapely builds for `Point.buffer(radius)`: [`BUFFER_VERTICES`] vertex
/// offsets from the centre, in GEOS's ring order (vertex 0 at `(+r, 0)`, then decreasing
/// angle).
#[derive(Clone, Debug, PartialEq)]
pub struct Buffer {
    radius: f64,
    offsets: [[f64; 2]; BUFFER_VERTICES],
    /// Smallest and largest offset along each axis (`[min_x, max_x, min_y, max_y]`).
    extent: [f64; 4],
}

impl Buffer {
    /// The 64-gon of radius `radius`, vertex `i` at offset `r·(cos θᵢ, sin θᵢ)`,
    /// `θᵢ = −(i·(2π/64))`, each product rounded once as in GEOS's `addDirectedFillet`.
    pub fn new(radius: f64) -> Self {
        let inc = (2.0 * core::f64::consts::PI) / BUFFER_VERTICES as f64;
        let mut offsets = [[0.0; 2]; BUFFER_VERTICES];
        let mut extent = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for (i, o) in offsets.iter_mut().enumerate() {
            let theta = -(i as f64 * inc);
            *o = [radius * math::cos(theta), radius * math::sin(theta)];
            extent[0] = extent[0].min(o[0]);
            extent[1] = extent[1].max(o[0]);
            extent[2] = extent[2].min(o[1]);
            extent[3] = extent[3].max(o[1]);
        }
        Buffer {
            radius,
            offsets,
            extent,
        }
    }

    /// The radius the polygon was built for.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The vertex offsets from the centre, in ring order.
    pub fn offsets(&self) -> &[[f64; 2]; BUFFER_VERTICES] {
        &self.offsets
    }

    /// Vertex `i` of the polygon centred at `c`: `c + offset[i]`, rounded once per coordinate
    /// (as GEOS computes it). `i` is taken modulo [`BUFFER_VERTICES`].
    #[inline]
    pub fn vertex(&self, c: [f64; 2], i: usize) -> [f64; 2] {
        let o = self.offsets[i % BUFFER_VERTICES];
        [c[0] + o[0], c[1] + o[1]]
    }

    /// The polygon centred at `c` meets the closed rectangle (shapely
    /// `Point(c).buffer(r).intersects(rect)`; this also covers `rect.contains(Point(c))`).
    ///
    /// 1. bounding boxes strictly apart → no (exact: `fl(c + o)` is monotone in `o`, so the
    ///    polygon's box is the centre plus the extreme offsets);
    /// 2. a vertex in the closed rectangle → yes (exact; catches every face contact);
    /// 3. otherwise the separating-axis test over the polygon's edges: the two convex sets
    ///    are disjoint iff all four rectangle corners lie strictly outside one edge's line
    ///    (the rectangle's own axes were tested in 1).
    pub fn intersects_rect(&self, c: [f64; 2], rect: &Rect) -> bool {
        let [min_x, max_x, min_y, max_y] = self.extent;
        if c[0] + max_x < rect.x0
            || c[0] + min_x > rect.x1
            || c[1] + max_y < rect.y0
            || c[1] + min_y > rect.y1
        {
            return false;
        }
        if (0..BUFFER_VERTICES).any(|i| rect.contains_closed(self.vertex(c, i))) {
            return true;
        }
        // The ring runs clockwise in the (s0, s1) axes (decreasing angle), so the interior is
        // to the right of each edge: a point p is strictly outside edge a→b when
        // cross(b − a, p − a) > 0.
        let corners = rect.corners();
        let mut a = self.vertex(c, 0);
        for i in 1..=BUFFER_VERTICES {
            let b = self.vertex(c, i);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let separated = corners
                .iter()
                .all(|p| ex * (p[1] - a[1]) - ey * (p[0] - a[0]) > 0.0);
            if separated {
                return false;
            }
            a = b;
        }
        true
    }
}

/// The Chebyshev "at" test of both domains: `|p0 − q0| ≤ tol` and `|p1 − q1| ≤ tol`
/// (the reference's `proximity_dist` boxes).
#[inline]
pub fn near(p: [f64; 2], q: [f64; 2], tol: f64) -> bool {
    math::abs(q[0] - p[0]) <= tol && math::abs(q[1] - p[1]) <= tol
}

/// Inside the unit square as the reference's `within_bounds` tests it: `0 ≤ s < 1` on both
/// axes (the upper edge is excluded).
#[inline]
pub fn in_unit_square(p: [f64; 2]) -> bool {
    (0.0..1.0).contains(&p[0]) && (0.0..1.0).contains(&p[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Rect = Rect::new(0.2, 0.45, 0.32, 0.33);

    #[test]
    fn strict_and_closed_containment() {
        assert!(R.contains_strict([0.3, 0.325]));
        assert!(!R.contains_strict([0.2, 0.325]), "boundary is not interior");
        assert!(R.contains_closed([0.2, 0.325]));
        assert!(R.contains_closed([0.45, 0.33]));
        assert!(!R.contains_closed([0.46, 0.33]));
    }

    #[test]
    fn segments_touching_the_boundary_intersect() {
        // ends exactly on the top edge
        assert!(R.intersects_segment([0.3, 0.2], [0.3, 0.32]));
        // passes through
        assert!(R.intersects_segment([0.3, 0.3], [0.3, 0.35]));
        // stops short
        assert!(!R.intersects_segment([0.3, 0.2], [0.3, 0.319]));
        // runs along an edge
        assert!(R.intersects_segment([0.1, 0.33], [0.2, 0.33]));
        // beside the corner
        assert!(!R.intersects_segment([0.19, 0.3], [0.19, 0.4]));
        // a zero-length segment is a point in the closed rectangle
        assert!(R.intersects_segment([0.45, 0.33], [0.45, 0.33]));
        assert!(!R.intersects_segment([0.5, 0.33], [0.5, 0.33]));
        // a diagonal that misses the corner, and one that clips it
        assert!(!R.intersects_segment([0.46, 0.3], [0.5, 0.34]));
        assert!(R.intersects_segment([0.42, 0.30], [0.46, 0.34]));
    }

    #[test]
    fn buffer_is_an_inscribed_64_gon() {
        let b = Buffer::new(0.03);
        assert_eq!(b.offsets()[0], [0.03, 0.0]);
        assert_eq!(b.offsets()[16][1], -0.03);
        assert_eq!(b.offsets()[32][0], -0.03);
        assert_eq!(b.offsets()[48][1], 0.03);
        for o in b.offsets() {
            assert!(math::hypot(o[0], o[1]) <= 0.03 + 1e-17);
        }
    }

    #[test]
    fn buffer_face_contact_and_corner_sliver() {
        let b = Buffer::new(0.03);
        let block = Rect::new(0.35, 0.7, 0.0, 0.3);
        // face region: distance 0.02 hits, 0.04 misses
        assert!(b.intersects_rect([0.5, 0.32], &block));
        assert!(!b.intersects_rect([0.5, 0.34], &block));
        // centre inside
        assert!(b.intersects_rect([0.5, 0.1], &block));
        // diagonal from the corner (0.7, 0.3): inside the inscribed radius hits, outside the
        // circle misses, and in the sliver between the circle and the polygon's edge midpoint
        // (angle π/64 off a vertex) the polygon misses although the exact disc would hit.
        let ang = core::f64::consts::PI / 4.0 + core::f64::consts::PI / 64.0;
        let at = |rad: f64| [0.7 + rad * math::cos(ang), 0.3 + rad * math::sin(ang)];
        assert!(b.intersects_rect(at(0.0299), &block));
        assert!(!b.intersects_rect(at(0.03001), &block));
        assert!(
            !b.intersects_rect(at(0.029995), &block),
            "sliver: disc hits, 64-gon not"
        );
    }

    #[test]
    fn thin_strip_crossing_between_vertices_is_found() {
        // a 0.01 strip that cuts the polygon near its extreme vertex only grazes it, and one
        // that crosses two edges with no vertex inside either shape
        let b = Buffer::new(0.03);
        let strip = Rect::new(0.0, 1.0, 0.529, 0.5291);
        assert!(b.intersects_rect([0.5, 0.5], &strip));
        let far = Rect::new(0.0, 1.0, 0.5301, 0.54);
        assert!(!b.intersects_rect([0.5, 0.5], &far));
    }

    #[test]
    fn near_and_bounds() {
        assert!(near([0.15, 0.75], [0.1, 0.8], 0.06));
        assert!(!near([0.15, 0.73], [0.1, 0.8], 0.06));
        assert!(in_unit_square([0.0, 0.999]));
        assert!(!in_unit_square([1.0, 0.5]));
        assert!(!in_unit_square([-1e-12, 0.5]));
        assert!(!in_unit_square([f64::NAN, 0.5]));
    }
}
