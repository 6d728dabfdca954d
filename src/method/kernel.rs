//! The hot loop for all-triangle meshes: per arc and frame, the diamond angle of the dihedral
//! angle straight from the arc's four corners, with no per-face pass and no normal buffer.
//!
//! An arc of faces (a, b, c) and (b, a, d) about edge a→b has normals n0 = (b−a)×(c−a) and
//! n1 = (a−b)×(d−b); that formula already carries the flip of an inconsistently wound
//! neighbour. The only random reads are the four corners, from one frame's positions (small
//! enough to stay in cache); everything else streams. Sixteen arcs go at once with AVX-512, or
//! eight with AVX2, when the CPU has it; the scalar path performs the same IEEE operations in the same order (no FMA), so
//! results are bitwise identical on every CPU, in any thread count.

use crate::method::topology::DualGraph;

/// Arcs as corner indices, pre-multiplied by 3 (index of x in an xyz-interleaved frame).
#[derive(Debug, Clone)]
pub struct TriArcs {
    /// Groups of 16 consecutive arcs: a×16, b×16, c×16, d×16.
    groups: Vec<[u32; 64]>,
    /// The arcs after the last full group: [a, b, c, d].
    tail: Vec<[u32; 4]>,
    /// Faces of every arc (cold: only read when a frame holds a zero-area face).
    faces: Vec<[u32; 2]>,
    /// Arcs across a welded seam: (arc, [a, b, c, a', b', d]), where a', b' are the second
    /// face's own copies of the edge. The groups compute them with a, b for both faces; their
    /// extremes are restored and refolded from each face's own corners after every batch.
    seam: Vec<(u32, [u32; 6])>,
    /// Triangles in no arc, checked for zero area separately; and every face's corners.
    uncovered: Vec<u32>,
    triangles: Vec<u32>,
    simd: Simd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Simd {
    None,
    Avx2,
    Avx512,
}

impl TriArcs {
    /// None unless every face is a triangle and every arc's edge is a side of both its faces.
    pub fn new(
        face_vertices: &[u32],
        face_starts: &[u32],
        vertex_count: usize,
        graph: &DualGraph,
    ) -> Option<TriArcs> {
        if !face_starts.windows(2).all(|w| w[1] - w[0] == 3)
            || 3 * vertex_count >= i32::MAX as usize
        {
            return None;
        }
        let tri = |f: u32| &face_vertices[3 * f as usize..3 * f as usize + 3];
        // The corner after the side from→to, if the face has that side.
        let opposite = |f: u32, from: u32, to: u32| {
            let t = tri(f);
            (0..3)
                .find(|&i| t[i] == from && t[(i + 1) % 3] == to)
                .map(|i| t[(i + 2) % 3])
        };
        let mut corners = Vec::with_capacity(graph.arcs.len());
        let mut seam = Vec::new();
        let mut covered = vec![false; face_starts.len() - 1];
        for (i, arc) in graph.arcs.iter().enumerate() {
            let [a, b] = arc.edge;
            let [a1, b1] = arc.edge1;
            let [f0, f1] = arc.faces;
            let c = opposite(f0, a, b)?;
            let d = if arc.flip {
                opposite(f1, a1, b1)?
            } else {
                opposite(f1, b1, a1)?
            };
            corners.push([3 * a, 3 * b, 3 * c, 3 * d]);
            if arc.edge1 != arc.edge {
                seam.push((i as u32, [3 * a, 3 * b, 3 * c, 3 * a1, 3 * b1, 3 * d]));
            }
            covered[f0 as usize] = true;
            covered[f1 as usize] = true;
        }
        let full = corners.len() / GROUP * GROUP;
        let groups = corners[..full]
            .chunks_exact(GROUP)
            .map(|g| {
                let mut out = [0u32; 4 * GROUP];
                for (i, arc) in g.iter().enumerate() {
                    for k in 0..4 {
                        out[GROUP * k + i] = arc[k];
                    }
                }
                out
            })
            .collect();
        Some(TriArcs {
            groups,
            tail: corners[full..].to_vec(),
            faces: graph.arcs.iter().map(|a| a.faces).collect(),
            seam,
            uncovered: (0..covered.len() as u32)
                .filter(|&f| !covered[f as usize])
                .collect(),
            triangles: face_vertices.to_vec(),
            simd: simd_available(),
        })
    }

    /// Uses the scalar path even where AVX2 is available (to test that both agree).
    pub fn force_scalar(&mut self) {
        self.simd = Simd::None;
    }

    /// Uses AVX2 even where AVX-512 is available (to test and compare); false if no AVX2.
    pub fn force_avx2(&mut self) -> bool {
        if self.simd == Simd::None {
            return false;
        }
        self.simd = Simd::Avx2;
        true
    }

    /// Folds `frames` (each xyz interleaved over every vertex) into the running extremes.
    /// `refold_seams`: some welded copies differ in these frames, so seam arcs are redone from
    /// each face's own corners (when copies are bitwise identical the kernel's value is exact).
    pub fn update(
        &self,
        frames: &[&[f32]],
        lo: &mut [f32],
        hi: &mut [f32],
        degenerate: &mut [bool],
        refold_seams: bool,
    ) {
        let full = GROUP * self.groups.len();
        let saved: Vec<(f32, f32)> = if refold_seams {
            self.seam
                .iter()
                .map(|&(arc, _)| (lo[arc as usize], hi[arc as usize]))
                .collect()
        } else {
            Vec::new()
        };
        let mut nan_groups = Vec::new();
        let (glo, ghi) = (&mut lo[..full], &mut hi[..full]);
        match self.simd {
            // SAFETY: the instruction set was detected at run time; every index is
            // < 3 × vertex count and each frame holds exactly 3 × vertex count floats (checked
            // by the caller).
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe {
                avx512::groups(&self.groups, frames, glo, ghi, &mut nan_groups)
            },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { avx2::groups(&self.groups, frames, glo, ghi, &mut nan_groups) },
            _ => scalar_groups(&self.groups, frames, glo, ghi, &mut nan_groups),
        }
        for p in frames {
            for (i, &corners) in self.tail.iter().enumerate() {
                let q = arc_q(p, corners);
                if q.is_nan() {
                    self.mark_degenerate(p, full + i, degenerate);
                }
                lo[full + i] = lo[full + i].min(q);
                hi[full + i] = hi[full + i].max(q);
            }
            // Rare: a zero-area face made some arc's angle undefined; find which face.
            for &g in &nan_groups {
                for arc in GROUP * g..GROUP * (g + 1) {
                    self.mark_degenerate(p, arc, degenerate);
                }
            }
            for &f in &self.uncovered {
                if triangle_normal(p, &self.triangles[3 * f as usize..3 * f as usize + 3])
                    == [0.0; 3]
                {
                    degenerate[f as usize] = true;
                }
            }
        }
        if refold_seams {
            self.refold_seams(frames, &saved, lo, hi, degenerate);
        }
    }

    /// Seam arcs from each face's own corners: the extremes before this batch, refolded.
    fn refold_seams(
        &self,
        frames: &[&[f32]],
        saved: &[(f32, f32)],
        lo: &mut [f32],
        hi: &mut [f32],
        degenerate: &mut [bool],
    ) {
        for (&(arc, corners), &(l, h)) in self.seam.iter().zip(saved) {
            let (mut l, mut h) = (l, h);
            for p in frames {
                let q = seam_arc_q(p, corners);
                if q.is_nan() {
                    self.mark_degenerate(p, arc as usize, degenerate);
                }
                l = l.min(q);
                h = h.max(q);
            }
            lo[arc as usize] = l;
            hi[arc as usize] = h;
        }
    }

    /// Arcs across a welded seam.
    pub fn seam_arc_count(&self) -> usize {
        self.seam.len()
    }

    fn mark_degenerate(&self, p: &[f32], arc: usize, degenerate: &mut [bool]) {
        for f in self.faces[arc] {
            if triangle_normal(p, &self.triangles[3 * f as usize..3 * f as usize + 3]) == [0.0; 3] {
                degenerate[f as usize] = true;
            }
        }
    }
}

const GROUP: usize = 16;

fn simd_available() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            return Simd::Avx512;
        }
        if std::is_x86_feature_detected!("avx2") {
            return Simd::Avx2;
        }
    }
    Simd::None
}

fn scalar_groups(
    groups: &[[u32; 4 * GROUP]],
    frames: &[&[f32]],
    lo: &mut [f32],
    hi: &mut [f32],
    nan_groups: &mut Vec<usize>,
) {
    for (g, group) in groups.iter().enumerate() {
        let mut nan = false;
        for p in frames {
            for i in 0..GROUP {
                let q = arc_q(
                    p,
                    [
                        group[i],
                        group[GROUP + i],
                        group[2 * GROUP + i],
                        group[3 * GROUP + i],
                    ],
                );
                nan |= q.is_nan();
                let j = GROUP * g + i;
                lo[j] = lo[j].min(q);
                hi[j] = hi[j].max(q);
            }
        }
        if nan {
            nan_groups.push(g);
        }
    }
}

fn triangle_normal(p: &[f32], t: &[u32]) -> [f32; 3] {
    let v = |i: u32| {
        [
            p[3 * i as usize],
            p[3 * i as usize + 1],
            p[3 * i as usize + 2],
        ]
    };
    let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
    let (u, w) = (
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
    );
    [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ]
}

/// The diamond angle of one arc in one frame; NaN when a face has zero area. The AVX2 path
/// below must perform exactly these operations in this order.
#[inline(always)]
pub fn arc_q(p: &[f32], [a, b, c, d]: [u32; 4]) -> f32 {
    let v = |i: u32| [p[i as usize], p[i as usize + 1], p[i as usize + 2]];
    let (a, b, c, d) = (v(a), v(b), v(c), v(d));
    let e = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let u = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let w = [d[0] - b[0], d[1] - b[1], d[2] - b[2]];
    let n0 = [
        e[1] * u[2] - e[2] * u[1],
        e[2] * u[0] - e[0] * u[2],
        e[0] * u[1] - e[1] * u[0],
    ];
    let n1 = [
        w[1] * e[2] - w[2] * e[1],
        w[2] * e[0] - w[0] * e[2],
        w[0] * e[1] - w[1] * e[0],
    ];
    let dot = n0[0] * n1[0] + n0[1] * n1[1] + n0[2] * n1[2];
    let k = [
        n0[1] * n1[2] - n0[2] * n1[1],
        n0[2] * n1[0] - n0[0] * n1[2],
        n0[0] * n1[1] - n0[1] * n1[0],
    ];
    let y = k[0] * e[0] + k[1] * e[1] + k[2] * e[2];
    let len = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    let x = dot * len;
    let r = y / (x.abs() + y.abs());
    let back = 2.0f32.copysign(y) - r;
    // + 0.0 turns −0 into +0, so min/max never face a tie between zeros of either sign.
    (if x < 0.0 { back } else { r }) + 0.0
}

/// [`arc_q`] across a seam: the first face (a, b, c), the second (b', a', d) with its own copies
/// a', b' of the edge. With a' = a and b' = b it performs exactly the operations of `arc_q`.
#[inline(always)]
pub fn seam_arc_q(p: &[f32], [a, b, c, a1, b1, d]: [u32; 6]) -> f32 {
    let v = |i: u32| [p[i as usize], p[i as usize + 1], p[i as usize + 2]];
    let (a, b, c, a1, b1, d) = (v(a), v(b), v(c), v(a1), v(b1), v(d));
    let e = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let e1 = [b1[0] - a1[0], b1[1] - a1[1], b1[2] - a1[2]];
    let u = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let w = [d[0] - b1[0], d[1] - b1[1], d[2] - b1[2]];
    let n0 = [
        e[1] * u[2] - e[2] * u[1],
        e[2] * u[0] - e[0] * u[2],
        e[0] * u[1] - e[1] * u[0],
    ];
    let n1 = [
        w[1] * e1[2] - w[2] * e1[1],
        w[2] * e1[0] - w[0] * e1[2],
        w[0] * e1[1] - w[1] * e1[0],
    ];
    let dot = n0[0] * n1[0] + n0[1] * n1[1] + n0[2] * n1[2];
    let k = [
        n0[1] * n1[2] - n0[2] * n1[1],
        n0[2] * n1[0] - n0[0] * n1[2],
        n0[0] * n1[1] - n0[1] * n1[0],
    ];
    let y = k[0] * e[0] + k[1] * e[1] + k[2] * e[2];
    let len = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    let x = dot * len;
    let r = y / (x.abs() + y.abs());
    let back = 2.0f32.copysign(y) - r;
    (if x < 0.0 { back } else { r }) + 0.0
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::GROUP;
    use std::arch::x86_64::*;

    /// `arc_q` for 8 arcs per group, folded into `lo`/`hi`; groups where some frame gave NaN
    /// are pushed to `nan_groups`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn groups(
        groups: &[[u32; 4 * GROUP]],
        frames: &[&[f32]],
        lo: &mut [f32],
        hi: &mut [f32],
        nan_groups: &mut Vec<usize>,
    ) {
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
        let sign_mask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MIN));
        let two = _mm256_set1_ps(2.0);
        let zero = _mm256_setzero_ps();
        for (g, group) in groups.iter().enumerate() {
            let mut nan = zero;
            for half in [0, 8] {
                let idx = |role: usize| {
                    _mm256_loadu_si256(group.as_ptr().add(GROUP * role + half) as *const __m256i)
                };
                let (ia, ib, ic, id) = (idx(0), idx(1), idx(2), idx(3));
                let at = GROUP * g + half;
                let mut vlo = _mm256_loadu_ps(lo.as_ptr().add(at));
                let mut vhi = _mm256_loadu_ps(hi.as_ptr().add(at));
                for p in frames {
                    let base = p.as_ptr();
                    // x, y as one 64-bit pair per vertex (as in the AVX-512 path), then
                    // de-interleaved: lo = x0 y0 x1 y1 | x2 y2 x3 y3, hi = x4 y4 … | x6 y6 ….
                    let gather = |i: __m256i| {
                        let pairs = |idx: __m128i| {
                            _mm256_castsi256_ps(_mm256_i32gather_epi64::<4>(
                                base as *const i64,
                                idx,
                            ))
                        };
                        let (lo, hi) = (
                            pairs(_mm256_castsi256_si128(i)),
                            pairs(_mm256_extracti128_si256::<1>(i)),
                        );
                        // Shuffles give x0 x1 x4 x5 | x2 x3 x6 x7; the permute restores the order.
                        let order = |v: __m256| {
                            _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(
                                _mm256_castps_pd(v),
                            ))
                        };
                        (
                            order(_mm256_shuffle_ps::<0b10_00_10_00>(lo, hi)),
                            order(_mm256_shuffle_ps::<0b11_01_11_01>(lo, hi)),
                            _mm256_i32gather_ps::<4>(base.add(2), i),
                        )
                    };
                    let (ax, ay, az) = gather(ia);
                    let (bx, by, bz) = gather(ib);
                    let (cx, cy, cz) = gather(ic);
                    let (dx, dy, dz) = gather(id);
                    let (ex, ey, ez) = (
                        _mm256_sub_ps(bx, ax),
                        _mm256_sub_ps(by, ay),
                        _mm256_sub_ps(bz, az),
                    );
                    let (ux, uy, uz) = (
                        _mm256_sub_ps(cx, ax),
                        _mm256_sub_ps(cy, ay),
                        _mm256_sub_ps(cz, az),
                    );
                    let (wx, wy, wz) = (
                        _mm256_sub_ps(dx, bx),
                        _mm256_sub_ps(dy, by),
                        _mm256_sub_ps(dz, bz),
                    );
                    let cross =
                        |ax: __m256, ay: __m256, az: __m256, bx: __m256, by: __m256, bz: __m256| {
                            (
                                _mm256_sub_ps(_mm256_mul_ps(ay, bz), _mm256_mul_ps(az, by)),
                                _mm256_sub_ps(_mm256_mul_ps(az, bx), _mm256_mul_ps(ax, bz)),
                                _mm256_sub_ps(_mm256_mul_ps(ax, by), _mm256_mul_ps(ay, bx)),
                            )
                        };
                    let dot =
                        |ax: __m256, ay: __m256, az: __m256, bx: __m256, by: __m256, bz: __m256| {
                            _mm256_add_ps(
                                _mm256_add_ps(_mm256_mul_ps(ax, bx), _mm256_mul_ps(ay, by)),
                                _mm256_mul_ps(az, bz),
                            )
                        };
                    let (n0x, n0y, n0z) = cross(ex, ey, ez, ux, uy, uz);
                    let (n1x, n1y, n1z) = cross(wx, wy, wz, ex, ey, ez);
                    let d = dot(n0x, n0y, n0z, n1x, n1y, n1z);
                    let (kx, ky, kz) = cross(n0x, n0y, n0z, n1x, n1y, n1z);
                    let y = dot(kx, ky, kz, ex, ey, ez);
                    let len = _mm256_sqrt_ps(dot(ex, ey, ez, ex, ey, ez));
                    let x = _mm256_mul_ps(d, len);
                    let r = _mm256_div_ps(
                        y,
                        _mm256_add_ps(_mm256_and_ps(x, abs_mask), _mm256_and_ps(y, abs_mask)),
                    );
                    let back = _mm256_sub_ps(_mm256_or_ps(two, _mm256_and_ps(y, sign_mask)), r);
                    let q = _mm256_add_ps(
                        _mm256_blendv_ps(r, back, _mm256_cmp_ps::<_CMP_LT_OQ>(x, zero)),
                        zero,
                    );
                    nan = _mm256_or_ps(nan, _mm256_cmp_ps::<_CMP_UNORD_Q>(q, q));
                    // min/max return the second operand when either is NaN: a NaN q leaves lo/hi.
                    vlo = _mm256_min_ps(q, vlo);
                    vhi = _mm256_max_ps(q, vhi);
                }
                _mm256_storeu_ps(lo.as_mut_ptr().add(at), vlo);
                _mm256_storeu_ps(hi.as_mut_ptr().add(at), vhi);
            }
            if _mm256_movemask_ps(nan) != 0 {
                nan_groups.push(g);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::GROUP;
    use std::arch::x86_64::*;

    /// The AVX2 kernel at 16 lanes: the same operations in the same order.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn groups(
        groups: &[[u32; 4 * GROUP]],
        frames: &[&[f32]],
        lo: &mut [f32],
        hi: &mut [f32],
        nan_groups: &mut Vec<usize>,
    ) {
        let abs_mask = _mm512_set1_epi32(0x7fff_ffff);
        let sign_mask = _mm512_set1_epi32(i32::MIN);
        let two = _mm512_set1_ps(2.0);
        let zero = _mm512_setzero_ps();
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
        let and = |a: __m512, m: __m512i| {
            _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(a), m))
        };
        for (g, group) in groups.iter().enumerate() {
            let idx = |role: usize| {
                _mm512_loadu_si512(group.as_ptr().add(GROUP * role) as *const __m512i)
            };
            let (ia, ib, ic, id) = (idx(0), idx(1), idx(2), idx(3));
            let at = GROUP * g;
            let mut vlo = _mm512_loadu_ps(lo.as_ptr().add(at));
            let mut vhi = _mm512_loadu_ps(hi.as_ptr().add(at));
            let mut nan: __mmask16 = 0;
            for p in frames {
                let base = p.as_ptr();
                // x and y of 8 vertices per 64-bit gather, then de-interleaved: a third fewer
                // loads than gathering x, y and z one float at a time.
                let gather = |i: __m512i| {
                    let xy_lo = _mm512_castsi512_ps(_mm512_i32gather_epi64::<4>(
                        _mm512_castsi512_si256(i),
                        base as *const i64,
                    ));
                    let xy_hi = _mm512_castsi512_ps(_mm512_i32gather_epi64::<4>(
                        _mm512_extracti64x4_epi64::<1>(i),
                        base as *const i64,
                    ));
                    (
                        _mm512_permutex2var_ps(xy_lo, even, xy_hi),
                        _mm512_permutex2var_ps(xy_lo, odd, xy_hi),
                        _mm512_i32gather_ps::<4>(i, base.add(2)),
                    )
                };
                let (ax, ay, az) = gather(ia);
                let (bx, by, bz) = gather(ib);
                let (cx, cy, cz) = gather(ic);
                let (dx, dy, dz) = gather(id);
                let (ex, ey, ez) = (
                    _mm512_sub_ps(bx, ax),
                    _mm512_sub_ps(by, ay),
                    _mm512_sub_ps(bz, az),
                );
                let (ux, uy, uz) = (
                    _mm512_sub_ps(cx, ax),
                    _mm512_sub_ps(cy, ay),
                    _mm512_sub_ps(cz, az),
                );
                let (wx, wy, wz) = (
                    _mm512_sub_ps(dx, bx),
                    _mm512_sub_ps(dy, by),
                    _mm512_sub_ps(dz, bz),
                );
                let cross =
                    |ax: __m512, ay: __m512, az: __m512, bx: __m512, by: __m512, bz: __m512| {
                        (
                            _mm512_sub_ps(_mm512_mul_ps(ay, bz), _mm512_mul_ps(az, by)),
                            _mm512_sub_ps(_mm512_mul_ps(az, bx), _mm512_mul_ps(ax, bz)),
                            _mm512_sub_ps(_mm512_mul_ps(ax, by), _mm512_mul_ps(ay, bx)),
                        )
                    };
                let dot =
                    |ax: __m512, ay: __m512, az: __m512, bx: __m512, by: __m512, bz: __m512| {
                        _mm512_add_ps(
                            _mm512_add_ps(_mm512_mul_ps(ax, bx), _mm512_mul_ps(ay, by)),
                            _mm512_mul_ps(az, bz),
                        )
                    };
                let (n0x, n0y, n0z) = cross(ex, ey, ez, ux, uy, uz);
                let (n1x, n1y, n1z) = cross(wx, wy, wz, ex, ey, ez);
                let d = dot(n0x, n0y, n0z, n1x, n1y, n1z);
                let (kx, ky, kz) = cross(n0x, n0y, n0z, n1x, n1y, n1z);
                let y = dot(kx, ky, kz, ex, ey, ez);
                let len = _mm512_sqrt_ps(dot(ex, ey, ez, ex, ey, ez));
                let x = _mm512_mul_ps(d, len);
                let r = _mm512_div_ps(y, _mm512_add_ps(and(x, abs_mask), and(y, abs_mask)));
                let signed_two = _mm512_castsi512_ps(_mm512_or_si512(
                    _mm512_castps_si512(two),
                    _mm512_castps_si512(and(y, sign_mask)),
                ));
                let back = _mm512_sub_ps(signed_two, r);
                let q = _mm512_add_ps(
                    _mm512_mask_blend_ps(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(x, zero), r, back),
                    zero,
                );
                nan |= _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(q, q);
                // As with AVX2: a NaN q leaves lo/hi as they were.
                vlo = _mm512_min_ps(q, vlo);
                vhi = _mm512_max_ps(q, vhi);
            }
            _mm512_storeu_ps(lo.as_mut_ptr().add(at), vlo);
            _mm512_storeu_ps(hi.as_mut_ptr().add(at), vhi);
            if nan != 0 {
                nan_groups.push(g);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seam_arcs_use_the_second_face_copies() {
        // a b c d, then copies a' b' of the edge (the same points, then b' moved).
        let mut p = vec![
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.5, -1.0, 0.3, 0.0, 0.0, 0.0, 1.0, 0.0,
            0.0,
        ];
        let (a, b, c, d, a1, b1) = (0, 3, 6, 9, 12, 15);
        let q = arc_q(&p, [a, b, c, d]);
        assert_eq!(seam_arc_q(&p, [a, b, c, a1, b1, d]).to_bits(), q.to_bits());
        p[16] = 0.2; // b' lifted: the second face tilts, the first does not
        assert_ne!(seam_arc_q(&p, [a, b, c, a1, b1, d]), q);
        assert_eq!(arc_q(&p, [a, b, c, d]).to_bits(), q.to_bits());
    }
}
