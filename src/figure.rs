//! The data of a scenario's figure, gathered as the scenario flies, in bounded memory.
//!
//! A figure has no use for more than a few thousand points per curve, but it must not lose a
//! peak. [`Figure`] keeps, per column, the minimum and the maximum of each bucket of consecutive
//! rows, at most [`BUCKETS`] buckets; when they are full, neighbouring buckets are merged and the
//! bucket width doubles (1, 2, 4, ... rows). Merging keeps the earlier of equal minima and the
//! later of equal maxima, as a bucket filled row by row does, so the result is the same as
//! bucketing the whole run at the final width: it depends on the rows alone. The first and last
//! row are kept too, so that each curve spans the run.
//!
//! The rule per curve: a run of at most `2 * BUCKETS` = 4000 rows keeps every row (buckets of one
//! or two rows hold both their rows), so its figure is the one drawn from the whole trace before
//! figures were streamed. A longer run keeps, per bucket of `2^j` rows (the smallest width that
//! needs at most [`BUCKETS`] buckets), the row of the bucket's minimum and the row of its maximum
//! in time order, plus the first and last row: at most 4002 points per curve, every peak among
//! them. (The figures of longer runs used to draw every `ceil(rows / 4000)`-th row, which could
//! step over a peak, and ended the time axis at the last row drawn rather than the last row.)

use hac_runtime::sim::Trace;

/// Buckets kept per column: two points each, so at most `2 * BUCKETS + 2` points per curve.
pub const BUCKETS: usize = 2000;

/// A point of a curve: the row's index in the run, its time and the value in display units.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    k: usize,
    t: f64,
    v: f64,
}

/// `v` is a strictly lower minimum than `m` (NaN is never one, and any number replaces it).
fn lower(v: f64, m: f64) -> bool {
    !v.is_nan() && (m.is_nan() || v < m)
}

/// `v` is a maximum at least as high as `m` (NaN is never one, and any number replaces it).
fn higher_or_level(v: f64, m: f64) -> bool {
    !v.is_nan() && (m.is_nan() || v >= m)
}

/// A scenario's figure data: what to draw (the trace's header) and, per column, a bounded
/// peak-preserving subset of its rows.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The columns, overlays, bands, events and plotted subset (no rows).
    pub header: Trace,
    /// Column of `t`.
    jt: usize,
    /// Rows per bucket (a power of two).
    width: usize,
    /// Rows seen.
    seen: usize,
    /// Per bucket, per column: (minimum, maximum). Bucket-major.
    buckets: Vec<[Point; 2]>,
    /// The first and the last row, per column.
    first: Vec<Point>,
    last: Vec<Point>,
}

impl Figure {
    /// An empty figure of `header`'s columns (its rows, if any, are not read: see
    /// [`Self::of_trace`]).
    pub fn new(header: &Trace) -> Self {
        let mut header = header.clone();
        header.data = Vec::new();
        let w = header.columns.len();
        Self {
            jt: header.index("t").unwrap_or(0),
            header,
            width: 1,
            seen: 0,
            buckets: Vec::with_capacity(BUCKETS * w),
            first: Vec::with_capacity(w),
            last: Vec::with_capacity(w),
        }
    }

    /// The figure of a kept trace: its rows pushed in order.
    pub fn of_trace(trace: &Trace) -> Self {
        let mut f = Self::new(trace);
        for row in trace.data.chunks_exact(trace.columns.len().max(1)) {
            f.push(row);
        }
        f
    }

    /// Add the next row (base units, the header's columns).
    pub fn push(&mut self, row: &[f64]) {
        let w = self.header.columns.len();
        let (k, t) = (self.seen, row[self.jt]);
        self.seen += 1;
        // The row opens a bucket (after a merge if all are taken: the row then opens the first
        // bucket of the wider ones, as `k = BUCKETS * width` is a multiple of the new width).
        let opens = w > 0 && k / self.width == self.buckets.len() / w;
        if opens && self.buckets.len() == BUCKETS * w {
            self.halve();
        }
        let points = row.iter().zip(&self.header.columns).map(|(v, c)| Point {
            k,
            t,
            v: v * c.per_base,
        });
        if k == 0 {
            self.first.extend(points.clone());
            self.last.extend(points.clone());
        } else {
            for (l, p) in self.last.iter_mut().zip(points.clone()) {
                *l = p;
            }
        }
        if opens {
            self.buckets.extend(points.map(|p| [p, p]));
        } else if w > 0 {
            let at = self.buckets.len() - w;
            for (b, p) in self.buckets[at..].iter_mut().zip(points) {
                if lower(p.v, b[0].v) {
                    b[0] = p;
                }
                if higher_or_level(p.v, b[1].v) {
                    b[1] = p;
                }
            }
        }
    }

    /// Merge neighbouring buckets: half as many, twice as wide.
    fn halve(&mut self) {
        let w = self.header.columns.len();
        let n = self.buckets.len() / w;
        for i in 0..n / 2 {
            for j in 0..w {
                let (a, b) = (
                    self.buckets[2 * i * w + j],
                    self.buckets[(2 * i + 1) * w + j],
                );
                let min = if lower(b[0].v, a[0].v) { b[0] } else { a[0] };
                let max = if higher_or_level(b[1].v, a[1].v) {
                    b[1]
                } else {
                    a[1]
                };
                self.buckets[i * w + j] = [min, max];
            }
        }
        self.buckets.truncate(n / 2 * w);
        self.width *= 2;
    }

    /// Rows pushed.
    pub fn rows(&self) -> usize {
        self.seen
    }

    /// Points held, over all columns: at most `(2 * BUCKETS + 2) * columns`, whatever the run's
    /// length.
    pub fn retained_points(&self) -> usize {
        2 * self.buckets.len() + self.first.len() + self.last.len()
    }

    /// Points the buffers can hold without growing (they are allocated once, full size).
    pub fn capacity_points(&self) -> usize {
        2 * self.buckets.capacity() + self.first.capacity() + self.last.capacity()
    }

    /// Rows per bucket now.
    pub fn bucket_width(&self) -> usize {
        self.width
    }

    /// Time of the first and of the last row (`None` before any row).
    pub fn time_span(&self) -> Option<(f64, f64)> {
        Some((self.first.get(self.jt)?.t, self.last.get(self.jt)?.t))
    }

    /// The curve of column `j`: (t, value in display units), in time order, each row once.
    pub fn curve(&self, j: usize) -> Vec<(f64, f64)> {
        let w = self.header.columns.len();
        let mut pts: Vec<Point> = Vec::with_capacity(2 * self.buckets.len() / w.max(1) + 2);
        pts.extend(self.first.get(j));
        for b in self.buckets.iter().skip(j).step_by(w.max(1)) {
            let (x, y) = if b[0].k <= b[1].k {
                (b[0], b[1])
            } else {
                (b[1], b[0])
            };
            pts.push(x);
            pts.push(y);
        }
        pts.extend(self.last.get(j));
        pts.dedup_by_key(|p| p.k);
        pts.into_iter().map(|p| (p.t, p.v)).collect()
    }
}

#[cfg(test)]
mod tests {
    use hac_runtime::sim::{Column, Trace};

    use super::*;

    fn trace(rows: usize, f: impl Fn(usize) -> f64) -> Trace {
        let mut tr = Trace::new(&[], &[], &[], 1, &|_| None).unwrap();
        tr.columns = ["t", "x"]
            .iter()
            .map(|n| Column {
                name: n.to_string(),
                unit: None,
                per_base: if *n == "x" { 2.0 } else { 1.0 },
            })
            .collect();
        tr.data = (0..rows).flat_map(|k| [k as f64 * 0.01, f(k)]).collect();
        tr
    }

    /// Up to 4000 rows every row is a point, exactly (a bucket of two holds both its rows, equal
    /// values included).
    #[test]
    fn a_short_run_keeps_every_row() {
        for rows in [0, 1, 2, 1999, 2000, 2001, 3999, 4000] {
            let tr = trace(rows, |k| ((k / 3) % 5) as f64 - 2.0);
            let fig = Figure::of_trace(&tr);
            let want: Vec<(f64, f64)> = tr
                .data
                .chunks_exact(2)
                .map(|r| (r[0], 2.0 * r[1]))
                .collect();
            assert_eq!(fig.curve(1), want, "{rows} rows");
        }
    }

    /// A long run keeps at most 4002 points per curve, among them every bucket's extremes: a
    /// one-row spike survives, and the result is the bucketing of the whole run at the final
    /// width however many halvings it took.
    #[test]
    fn a_long_run_is_bounded_and_keeps_its_peaks() {
        let rows = 1_000_003;
        let spike = 777_777;
        let f = |k: usize| {
            if k == spike {
                50.0
            } else if k == spike + 1 {
                -40.0
            } else {
                (k as f64 * 1e-3).sin()
            }
        };
        let tr = trace(rows, f);
        let fig = Figure::of_trace(&tr);
        let c = fig.curve(1);
        assert!(c.len() <= 2 * BUCKETS + 2, "{}", c.len());
        assert!(fig.retained_points() <= (2 * BUCKETS + 2) * 2);
        assert_eq!(fig.capacity_points(), Figure::new(&tr).capacity_points());
        assert!(c.contains(&(spike as f64 * 0.01, 100.0)));
        assert!(c.contains(&((spike + 1) as f64 * 0.01, -80.0)));
        assert_eq!(c.first(), Some(&(0.0, 0.0)));
        assert_eq!(c.last().unwrap().0, (rows - 1) as f64 * 0.01);
        // Direct bucketing at the final width.
        let width = fig.bucket_width();
        assert!(rows.div_ceil(width) <= BUCKETS && rows.div_ceil(width / 2) > BUCKETS);
        let mut want = vec![(0.0, 0.0)];
        for b in 0..rows.div_ceil(width) {
            let ks = b * width..((b + 1) * width).min(rows);
            let (mut lo, mut hi) = (ks.start, ks.start);
            for k in ks {
                if f(k) < f(lo) {
                    lo = k;
                }
                if f(k) >= f(hi) {
                    hi = k;
                }
            }
            let (a, b) = (lo.min(hi), lo.max(hi));
            want.push((a as f64 * 0.01, 2.0 * f(a)));
            if b != a {
                want.push((b as f64 * 0.01, 2.0 * f(b)));
            }
        }
        let end = ((rows - 1) as f64 * 0.01, 2.0 * f(rows - 1));
        if want.last() != Some(&end) {
            want.push(end);
        }
        want.dedup();
        assert_eq!(c, want);
    }
}
