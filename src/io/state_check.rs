//! [`State::validate`]: everything the hierarchy code indexes with, checked on load, so a state
//! whose checksum was recomputed over bad values is refused instead of panicking later.

use super::state::State;
use crate::method::tree;
use crate::method::unionfind::UnionFind;

impl State {
    /// Checks the state's internal consistency: the mesh, the tree (a forest over the faces,
    /// arcs in range), the merges (distinct cut arcs), the stored labels (what the tree and the
    /// merges give) and the report (a JSON object). The message says what is wrong.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let bad = |what: String| {
            Err(format!(
                "state file is inconsistent: {what}; re-run `rigidseg segment`"
            ))
        };
        let seg = &self.segmentation;
        let n = seg.face_count;
        if self.positions.len() != 3 * self.vertex_count
            || self.face_starts.len() != n + 1
            || self.face_starts.first() != Some(&0)
        {
            return bad("mesh arrays have the wrong lengths".into());
        }
        if let Err(e) = self.mesh().validate() {
            return bad(format!("mesh: {e}"));
        }
        if !(seg.t1.is_finite() && seg.t1 >= 0.0 && seg.t2.is_finite() && seg.t2 >= 0.0) {
            return bad(format!("thresholds t1 = {}, t2 = {}", seg.t1, seg.t2));
        }
        let mut uf = UnionFind::new(n);
        for (i, a) in seg.tree.iter().enumerate() {
            if a.faces.iter().any(|&f| f as usize >= n) || a.arc as usize >= self.arc_count {
                return bad(format!("tree arc {i} refers to a face or arc out of range"));
            }
            if !a.weight.is_finite() {
                return bad(format!("tree arc {i} has weight {}", a.weight));
            }
            if !uf.union(a.faces[0], a.faces[1]) {
                return bad(format!("tree arc {i} closes a cycle"));
            }
        }
        let mut seen = vec![false; seg.tree.len()];
        for &m in &seg.merges {
            let m = m as usize;
            if m < seg.uncut || m >= seg.tree.len() || std::mem::replace(&mut seen[m], true) {
                return bad(format!("merge of tree arc {m} is not a distinct cut arc"));
            }
        }
        if self.t1_labels != tree::t1_components(n, &seg.tree, seg.uncut).labels() {
            return bad("the stored t1 labels do not follow from the tree".into());
        }
        let joins = n - seg.d2;
        if joins > seg.tree.len() {
            return bad("more segments joined than the tree has arcs".into());
        }
        let order = seg.join_order();
        if seg.face_labels != tree::labels_after_joins(n, &seg.tree, &order[..joins]) {
            return bad("the stored labels do not follow from the tree and merges".into());
        }
        let frames = &self.sample;
        if frames.numbers.len() != frames.positions.len()
            || frames
                .positions
                .iter()
                .any(|f| f.len() != self.positions.len())
            || frames
                .numbers
                .windows(2)
                .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
            || frames.numbers.iter().any(|n| !n.is_finite())
        {
            return bad("the frame sample is not ascending finite frames of the mesh".into());
        }
        let groups = &self.label_groups;
        if groups
            .iter()
            .enumerate()
            .any(|(v, &g)| g as usize > v || groups[g as usize] != g)
        {
            return bad("the vertex groups do not name their lowest members".into());
        }
        if let Some(p) = &self.pieces {
            let count = self.piece_count();
            if p.of_face.iter().any(|&x| x as usize >= count)
                || p.rows.iter().any(|x| !x.is_finite())
            {
                return bad("the stored pieces are out of range or not finite".into());
            }
        }
        match serde_json::from_str::<serde_json::Value>(&self.report) {
            Ok(serde_json::Value::Object(_)) => Ok(()),
            _ => Err(
                "the state's stored report is not a JSON object; re-run `rigidseg segment`".into(),
            ),
        }
    }
}
