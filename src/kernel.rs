//! The hot loop for all-triangle meshes: per arc and frame, the diamond angle of the dihedral
//! angle straight from the arc's four corners, with no per-face pass and no normal buffer.
//!
//! An arc of faces (a, b, c) and (b, a, d) about edge a→b has normals n0 = (b−a)×(c−a) and
//! n1 = (a−b)×(d−b); that formula already carries the flip of an inconsistently wound
//! neighbour. The only random reads are the four corners, from one frame's positions (small
//! enough to stay in cache); everything else streams. Eight arcs go at once with AVX2 when the
//! CPU has it; the scalar path performs the same IEEE operations in the same order (no FMA), so
//! results are bitwise identical on every CPU, in any thread count.

use crate::topology::DualGraph;

/// Arcs as corner indices, pre-multiplied by 3 (index of x in an xyz-interleaved frame).
#[derive(Debug, Clone)]
pub struct TriArcs {
    /// Groups of 8 consecutive arcs: a×8, b×8, c×8, d×8.
    groups: Vec<[u32; 32]>,
    /// The arcs after the last full group: [a, b, c, d].
    tail: Vec<[u32; 4]>,
    /// Faces of every arc (cold: only read when a frame holds a zero-area face).
    faces: Vec<[u32; 2]>,
    /// Triangles in no arc, checked for zero area separately; and every face's corners.
    uncovered: Vec<u32>,
    triangles: Vec<u32>,
    simd: bool,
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
        let mut covered = vec![false; face_starts.len() - 1];
        for arc in &graph.arcs {
            let [a, b] = arc.edge;
            let [f0, f1] = arc.faces;
            let c = opposite(f0, a, b)?;
            let d = if arc.flip {
                opposite(f1, a, b)?
            } else {
                opposite(f1, b, a)?
            };
            corners.push([3 * a, 3 * b, 3 * c, 3 * d]);
            covered[f0 as usize] = true;
            covered[f1 as usize] = true;
        }
        let full = corners.len() / 8 * 8;
        let groups = corners[..full]
            .chunks_exact(8)
            .map(|g| {
                let mut out = [0u32; 32];
                for (i, arc) in g.iter().enumerate() {
                    for k in 0..4 {
                        out[8 * k + i] = arc[k];
                    }
                }
                out
            })
            .collect();
        Some(TriArcs {
            groups,
            tail: corners[full..].to_vec(),
            faces: graph.arcs.iter().map(|a| a.faces).collect(),
            uncovered: (0..covered.len() as u32)
                .filter(|&f| !covered[f as usize])
                .collect(),
            triangles: face_vertices.to_vec(),
            simd: simd_available(),
        })
    }

    /// Uses the scalar path even where AVX2 is available (to test that both agree).
    pub fn force_scalar(&mut self) {
        self.simd = false;
    }

    /// Folds `frames` (each xyz interleaved over every vertex) into the running extremes.
    pub fn update(
        &self,
        frames: &[&[f32]],
        lo: &mut [f32],
        hi: &mut [f32],
        degenerate: &mut [bool],
    ) {
        let full = 8 * self.groups.len();
        let mut nan_groups = Vec::new();
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            // SAFETY: AVX2 was detected at run time; every index is < 3 × vertex count and
            // each frame holds exactly 3 × vertex count floats (checked by the caller).
            unsafe {
                avx2::groups(
                    &self.groups,
                    frames,
                    &mut lo[..full],
                    &mut hi[..full],
                    &mut nan_groups,
                )
            };
        }
        if !self.simd {
            for (g, group) in self.groups.iter().enumerate() {
                let mut nan = false;
                for p in frames {
                    for i in 0..8 {
                        let q = arc_q(p, [group[i], group[8 + i], group[16 + i], group[24 + i]]);
                        nan |= q.is_nan();
                        lo[8 * g + i] = lo[8 * g + i].min(q);
                        hi[8 * g + i] = hi[8 * g + i].max(q);
                    }
                }
                if nan {
                    nan_groups.push(g);
                }
            }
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
                for arc in 8 * g..8 * g + 8 {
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
    }

    fn mark_degenerate(&self, p: &[f32], arc: usize, degenerate: &mut [bool]) {
        for f in self.faces[arc] {
            if triangle_normal(p, &self.triangles[3 * f as usize..3 * f as usize + 3]) == [0.0; 3] {
                degenerate[f as usize] = true;
            }
        }
    }
}

fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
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

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// `arc_q` for 8 arcs per group, folded into `lo`/`hi`; groups where some frame gave NaN
    /// are pushed to `nan_groups`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn groups(
        groups: &[[u32; 32]],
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
            let idx = group.as_ptr() as *const __m256i;
            let (ia, ib, ic, id) = (
                _mm256_loadu_si256(idx),
                _mm256_loadu_si256(idx.add(1)),
                _mm256_loadu_si256(idx.add(2)),
                _mm256_loadu_si256(idx.add(3)),
            );
            let mut vlo = _mm256_loadu_ps(lo.as_ptr().add(8 * g));
            let mut vhi = _mm256_loadu_ps(hi.as_ptr().add(8 * g));
            let mut nan = zero;
            for p in frames {
                let base = p.as_ptr();
                let gather = |i: __m256i| {
                    (
                        _mm256_i32gather_ps::<4>(base, i),
                        _mm256_i32gather_ps::<4>(base.add(1), i),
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
            _mm256_storeu_ps(lo.as_mut_ptr().add(8 * g), vlo);
            _mm256_storeu_ps(hi.as_mut_ptr().add(8 * g), vhi);
            if _mm256_movemask_ps(nan) != 0 {
                nan_groups.push(g);
            }
        }
    }
}
