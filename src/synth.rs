//! Synthetic articulated animations with known rigid parts: chains of tubes, skinned smoothly
//! across their joints. Used by `rigidseg demo`, the tests and the benchmarks.

use crate::mesh::Mesh;
use glam::{DAffine3, DVec3};

/// One chain of tube links along +x, bending at each joint.
#[derive(Debug, Clone)]
pub struct TubeChain {
    pub links: usize,
    pub link_length: f64,
    pub radius: f64,
    pub rings_per_link: usize,
    pub sides: usize,
    /// Half-width of the skinned blend around each joint, as a fraction of a link.
    pub blend: f64,
    /// Quads instead of triangle pairs.
    pub quads: bool,
    /// Peak joint angle in radians.
    pub amplitude: f64,
    /// Where the chain sits in the rest pose.
    pub placement: DAffine3,
}

impl Default for TubeChain {
    fn default() -> Self {
        TubeChain {
            links: 3,
            link_length: 1.0,
            radius: 0.18,
            rings_per_link: 12,
            sides: 12,
            blend: 0.12,
            quads: false,
            amplitude: 0.7,
            placement: DAffine3::IDENTITY,
        }
    }
}

/// A multi-chain animation: the mesh, the rest-frame skinning, and the truth per face.
#[derive(Debug, Clone)]
pub struct Articulated {
    pub chains: Vec<TubeChain>,
    pub mesh: Mesh,
    /// Rigid part of every face (numbered across chains).
    pub face_part: Vec<u32>,
    /// Faces whose corners move with more than one part (the skinned joint zones).
    pub face_in_joint: Vec<bool>,
    /// Rigid part of every vertex (the bone with the largest weight).
    pub vertex_part: Vec<u32>,
    /// Frames in a cycle of the motion.
    pub period: usize,
    /// A rigid motion of the whole set, applied on top of the articulation.
    pub global_motion: bool,
    skin: Vec<Skin>,
}

#[derive(Debug, Clone, Copy)]
struct Skin {
    chain: u32,
    link: u32,
    /// Weight of `link − 1` (the rest goes to `link`).
    prev_weight: f64,
    local: DVec3,
}

impl Articulated {
    pub fn new(chains: Vec<TubeChain>, period: usize) -> Articulated {
        let mut positions = Vec::new();
        let mut polys: Vec<Vec<u32>> = Vec::new();
        let (mut face_part, mut face_in_joint, mut vertex_part, mut skin) =
            (vec![], vec![], vec![], vec![]);
        let mut rng = Lcg(0x9e37_79b9_7f4a_7c15);
        let mut part_base = 0u32;
        for (ci, c) in chains.iter().enumerate() {
            let base = (positions.len() / 3) as u32;
            let rings = c.links * c.rings_per_link + 1;
            let dx = c.link_length / c.rings_per_link as f64;
            for r in 0..rings {
                for s in 0..c.sides {
                    let phi = std::f64::consts::TAU * s as f64 / c.sides as f64;
                    // Jitter breaks exact symmetry so that no two arcs tie by construction.
                    let jitter = DVec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5)
                        * 0.02
                        * dx;
                    let local =
                        DVec3::new(r as f64 * dx, c.radius * phi.cos(), c.radius * phi.sin())
                            + jitter;
                    let (link, prev_weight) = c.skin_at(local.x);
                    let world = c.placement.transform_point3(local);
                    positions.extend([world.x as f32, world.y as f32, world.z as f32]);
                    let bone = if prev_weight > 0.5 { link - 1 } else { link };
                    vertex_part.push(part_base + bone as u32);
                    skin.push(Skin {
                        chain: ci as u32,
                        link: link as u32,
                        prev_weight,
                        local,
                    });
                }
            }
            for r in 0..rings - 1 {
                for s in 0..c.sides {
                    let v = |rr: usize, ss: usize| base + (rr * c.sides + ss % c.sides) as u32;
                    let (a, b, cc, d) = (v(r, s), v(r + 1, s), v(r + 1, s + 1), v(r, s + 1));
                    let quads: Vec<Vec<u32>> = if c.quads {
                        vec![vec![a, b, cc, d]]
                    } else {
                        vec![vec![a, b, cc], vec![a, cc, d]]
                    };
                    for q in quads {
                        let xs = (r as f64 + 0.5) * dx;
                        let link = ((xs / c.link_length) as usize).min(c.links - 1);
                        let in_joint = q.iter().any(|&vi| {
                            let sk = skin[vi as usize];
                            sk.prev_weight > 0.0 || sk.link as usize != link
                        });
                        face_part.push(part_base + link as u32);
                        face_in_joint.push(in_joint);
                        polys.push(q);
                    }
                }
            }
            part_base += c.links as u32;
        }
        let mesh = Mesh::from_polygons(positions, &polys).expect("synthetic mesh is valid");
        Articulated {
            chains,
            mesh,
            face_part,
            face_in_joint,
            vertex_part,
            period: period.max(1),
            global_motion: true,
            skin,
        }
    }

    /// A jointed creature: a four-link spine (head, chest, belly, tail) and four two-link legs.
    pub fn creature() -> Articulated {
        let spine = TubeChain {
            links: 4,
            radius: 0.25,
            rings_per_link: 14,
            sides: 14,
            ..Default::default()
        };
        let mut chains = vec![spine];
        for (i, (x, z)) in [(0.9, 0.45), (0.9, -0.45), (2.9, 0.45), (2.9, -0.45)]
            .into_iter()
            .enumerate()
        {
            let placement = DAffine3::from_translation(DVec3::new(x, -0.3, z))
                * DAffine3::from_rotation_z(-std::f64::consts::FRAC_PI_2 + 0.1 * i as f64);
            chains.push(TubeChain {
                links: 2,
                link_length: 0.8,
                radius: 0.12,
                rings_per_link: 14,
                sides: 14,
                placement,
                ..Default::default()
            });
        }
        Articulated::new(chains, 24)
    }

    /// A character of limbs of very different sizes, each a smoothly skinned chain: a thick
    /// three-link body, a thin four-link tail and a two-link finger one tenth of the body's
    /// length; `detail` rings per link of the body (the others in proportion), so the same shape
    /// comes at any resolution (detail 4: 360 faces; 24: about 4,000; 200: about 300,000).
    pub fn limbs(detail: usize) -> Articulated {
        let detail = detail.max(2);
        let sides = (detail * 3 / 4).max(6);
        let body = TubeChain {
            links: 3,
            radius: 0.3,
            rings_per_link: detail,
            sides,
            ..Default::default()
        };
        let tail = TubeChain {
            links: 4,
            link_length: 0.6,
            radius: 0.08,
            rings_per_link: (detail * 6 / 10).max(3),
            sides: (sides / 2).max(6),
            placement: DAffine3::from_translation(DVec3::new(0.0, 1.5, 0.0)),
            ..Default::default()
        };
        let finger = TubeChain {
            links: 2,
            link_length: 0.25,
            radius: 0.04,
            rings_per_link: (detail / 4).max(3),
            sides: (sides / 2).max(6),
            placement: DAffine3::from_translation(DVec3::new(0.0, -1.5, 0.0)),
            ..Default::default()
        };
        Articulated::new(vec![body, tail, finger], 16)
    }

    pub fn part_count(&self) -> usize {
        self.chains.iter().map(|c| c.links).sum()
    }

    /// Positions of frame `t` (xyz interleaved, f32 as a cache stores them).
    pub fn frame(&self, t: usize) -> Vec<f32> {
        let phase = std::f64::consts::TAU * t as f64 / self.period as f64;
        let global = if self.global_motion {
            DAffine3::from_translation(DVec3::new(
                0.3 * phase.sin(),
                0.1 * t as f64 / self.period as f64,
                -0.2 * phase.cos(),
            )) * DAffine3::from_rotation_y(0.4 * phase.sin())
        } else {
            DAffine3::IDENTITY
        };
        // Per chain, per link: the transform from rest to this frame.
        let transforms: Vec<Vec<DAffine3>> = self
            .chains
            .iter()
            .enumerate()
            .map(|(ci, c)| {
                let mut links = vec![global];
                for j in 1..c.links {
                    // Two bending axes with different phases, like a ball joint: a hinge alone
                    // would leave the faces whose normal is its axis unmoved.
                    let a = phase + 1.3 * j as f64 + 0.7 * ci as f64;
                    let rot = glam::DQuat::from_rotation_z(c.amplitude * a.sin())
                        * glam::DQuat::from_rotation_y(0.8 * c.amplitude * (2.0 * a).cos());
                    let joint = DVec3::new(j as f64 * c.link_length, 0.0, 0.0);
                    let bend = DAffine3::from_translation(joint)
                        * DAffine3::from_quat(rot)
                        * DAffine3::from_translation(-joint);
                    let prev = links[j - 1];
                    links.push(prev * bend);
                }
                links.into_iter().map(|t| c.placement * t).collect()
            })
            .collect();
        let mut out = Vec::with_capacity(3 * self.skin.len());
        for s in &self.skin {
            let t = &transforms[s.chain as usize];
            let p = t[s.link as usize].transform_point3(s.local);
            let p = if s.prev_weight > 0.0 {
                p * (1.0 - s.prev_weight)
                    + t[s.link as usize - 1].transform_point3(s.local) * s.prev_weight
            } else {
                p
            };
            out.extend([p.x as f32, p.y as f32, p.z as f32]);
        }
        out
    }

    /// Writes the frames as one OBJ file per frame (for tests and demos of the OBJ path).
    pub fn obj_text(&self, positions: &[f32]) -> String {
        let mut s = String::with_capacity(positions.len() * 12);
        use std::fmt::Write;
        for p in positions.chunks_exact(3) {
            let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
        }
        for f in 0..self.mesh.face_count() {
            s.push('f');
            for &v in self.mesh.face(f) {
                let _ = write!(s, " {}", v + 1);
            }
            s.push('\n');
        }
        s
    }
}

impl TubeChain {
    /// (link, weight of the previous link) for a point at local x.
    fn skin_at(&self, x: f64) -> (usize, f64) {
        let h = self.blend * self.link_length;
        let link = ((x / self.link_length) as usize).min(self.links - 1);
        for j in 1..self.links {
            let joint = j as f64 * self.link_length;
            if (x - joint).abs() < h {
                let s = ((x - (joint - h)) / (2.0 * h)).clamp(0.0, 1.0);
                let s = s * s * (3.0 - 2.0 * s);
                return (j, 1.0 - s);
            }
        }
        (link, 0.0)
    }
}

/// A small deterministic generator (no dependency, same numbers everywhere).
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [0, 1).
    #[allow(clippy::should_implement_trait)] // not an iterator: it never ends
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Frames of an [`Articulated`] animation computed on demand, as a frame source.
pub struct SynthSource {
    anim: std::sync::Arc<Articulated>,
    numbers: Vec<f64>,
}

impl SynthSource {
    pub fn new(anim: std::sync::Arc<Articulated>, frames: usize) -> SynthSource {
        SynthSource {
            anim,
            numbers: (1..=frames).map(|i| i as f64).collect(),
        }
    }
}

impl crate::source::FrameSource for SynthSource {
    fn name(&self) -> &str {
        "synthetic animation"
    }

    fn format(&self) -> &'static str {
        "synthetic"
    }

    fn vertex_count(&self) -> usize {
        self.anim.mesh.vertex_count()
    }

    fn frame_numbers(&self) -> &[f64] {
        &self.numbers
    }

    fn read_frame(&mut self, index: usize, buf: &mut crate::source::FrameBuf) -> crate::Result<()> {
        *buf.owned() = self.anim.frame(index);
        Ok(())
    }

    fn bytes_read(&self) -> u64 {
        0
    }
}

/// How well labels recover the known parts: for each part, the share of its faces (outside the
/// joint zones) that fall in its most common segment, and whether segments map one-to-one.
pub fn part_agreement(anim: &Articulated, face_labels: &[u32]) -> (f64, bool) {
    let parts = anim.part_count();
    let segments = face_labels.iter().max().map_or(0, |m| *m as usize + 1);
    let mut counts = vec![vec![0usize; segments]; parts];
    for f in 0..face_labels.len() {
        if !anim.face_in_joint[f] {
            counts[anim.face_part[f] as usize][face_labels[f] as usize] += 1;
        }
    }
    let mut worst: f64 = 1.0;
    let mut best_segment = Vec::new();
    for c in &counts {
        let total: usize = c.iter().sum();
        let (best, n) = c
            .iter()
            .enumerate()
            .max_by_key(|(_, n)| **n)
            .map(|(i, n)| (i, *n))
            .unwrap_or((0, 0));
        worst = worst.min(n as f64 / total.max(1) as f64);
        best_segment.push(best);
    }
    let mut seen = best_segment.clone();
    seen.sort_unstable();
    seen.dedup();
    (worst, seen.len() == parts && segments == parts)
}
