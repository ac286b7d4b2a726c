//! The thesis's backtracking tree (2.3, 3.5, 4.2.4: `btree`, `ins_tree`, `remove_tree`).
//!
//! A binary tree of depth `DEPTH` (the thesis: 4, a 4 x 8 matrix) stored level by level: node
//! (level, sel), both 1-based, has children (level+1, 2·sel−1) and (level+1, 2·sel); the root (1, 1)
//! is the start. A pointer (level, sel) names the node the robot is working from.
//!
//! Statuses follow the prose of section 3.5, not the pseudo-code of `ins_tree` (which gives the
//! first new child 1 and the second 0, and whose `main` reads 1 as "reached for the first time"):
//! - [`UNCHECKED`] (0): not yet checked; a collision here computes new waypoints (`newmiddle`).
//!   Every new node, both children alike, starts here.
//! - [`TWO_LEFT`] (1): checked, two children to try.
//! - [`ONE_LEFT`] (2): checked, one child left (set by a one-child insertion, or by `remove_tree`
//!   after the first of two children failed).
//! - [`IMPOSSIBLE`] (3): ruled out; empty placeholder children get it too.
//!
//! All-zero bytes are a valid empty tree (no root, pointer at level 0).

use crate::geometry::Point2;

/// Status: not yet checked.
pub const UNCHECKED: u8 = 0;
/// Status: checked, two children to try.
pub const TWO_LEFT: u8 = 1;
/// Status: checked, one child left.
pub const ONE_LEFT: u8 = 2;
/// Status: impossible.
pub const IMPOSSIBLE: u8 = 3;

/// Deepest tree supported (the node array is sized for it).
pub const MAX_DEPTH: usize = 8;
const MAX_NODES: usize = (1 << MAX_DEPTH) - 1;

/// One tree node (`struct('pos', …, 'confir', …)`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Node {
    /// Waypoint, metres, world frame (meaningful only if `has_position`).
    pub position: Point2,
    /// One of [`UNCHECKED`], [`TWO_LEFT`], [`ONE_LEFT`], [`IMPOSSIBLE`].
    pub status: u8,
    /// False for the empty placeholder of a duplicate (`pos = []`).
    pub has_position: bool,
    /// True once the slot has been written (the thesis's matrix grows on demand).
    pub exists: bool,
}

/// What [`Tree::insert`] did (the four `n1`/`n2` cases).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Insertion {
    /// Both new (n1 = n2 = 0): two children, pointer on the first.
    Both,
    /// Only the first new: one child at 2·sel−1, placeholder sibling, parent [`ONE_LEFT`].
    First,
    /// Only the second new: one child at 2·sel, placeholder sibling, parent [`ONE_LEFT`].
    Second,
    /// Neither new: parent [`IMPOSSIBLE`], pointer back up (`remove_tree`).
    Neither,
}

/// The backtracking tree, depth `DEPTH` (1..=[`MAX_DEPTH`]).
#[derive(Debug, Clone)]
pub struct Tree<const DEPTH: usize = 4> {
    nodes: [Node; MAX_NODES],
    level: u8,
    sel: u16,
}

impl<const DEPTH: usize> Default for Tree<DEPTH> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const DEPTH: usize> Tree<DEPTH> {
    const DEPTH_OK: () = assert!(DEPTH >= 1 && DEPTH <= MAX_DEPTH, "tree depth out of range");

    /// An empty tree (no root).
    pub const fn new() -> Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::DEPTH_OK;
        Self {
            nodes: [Node {
                position: Point2::new(0.0, 0.0),
                status: UNCHECKED,
                has_position: false,
                exists: false,
            }; MAX_NODES],
            level: 0,
            sel: 0,
        }
    }

    /// Maximum depth, levels.
    pub const fn depth(&self) -> usize {
        DEPTH
    }

    fn index(level: usize, sel: usize) -> Option<usize> {
        if level == 0 || level > DEPTH || level > MAX_DEPTH || sel == 0 || sel > 1 << (level - 1) {
            return None;
        }
        Some((1 << (level - 1)) - 1 + sel - 1)
    }

    fn slot(&mut self, level: usize, sel: usize) -> Option<&mut Node> {
        Self::index(level, sel).and_then(|i| self.nodes.get_mut(i))
    }

    /// Forgets everything and plants the root (1, 1) at `start` (`ins_tree` at level 0).
    pub fn reset(&mut self, start: Point2) {
        #[allow(clippy::let_unit_value)]
        let () = Self::DEPTH_OK;
        self.nodes.fill(Node::default());
        if let Some(root) = self.slot(1, 1) {
            *root = Node {
                position: start,
                status: UNCHECKED,
                has_position: true,
                exists: true,
            };
        }
        self.level = 1;
        self.sel = 1;
    }

    /// Node (`level`, `sel`), 1-based, if it has been written.
    pub fn node(&self, level: usize, sel: usize) -> Option<&Node> {
        Self::index(level, sel)
            .and_then(|i| self.nodes.get(i))
            .filter(|n| n.exists)
    }

    /// The pointer (level, sel); level 0 for an empty tree.
    pub fn pointer(&self) -> (usize, usize) {
        (self.level as usize, self.sel as usize)
    }

    /// The node under the pointer.
    pub fn current(&self) -> Option<&Node> {
        self.node(self.level as usize, self.sel as usize)
    }

    /// True once the root is ruled out: every branch from it is impossible.
    pub fn is_impossible(&self) -> bool {
        self.node(1, 1).is_some_and(|n| n.status == IMPOSSIBLE)
    }

    /// Deepest level holding a node.
    pub fn depth_used(&self) -> usize {
        (1..=DEPTH)
            .filter(|&l| (1..=1usize << (l - 1)).any(|s| self.node(l, s).is_some()))
            .max()
            .unwrap_or(0)
    }

    /// Calls `f(level, sel, node)` for every written node, level by level.
    pub fn for_each(&self, mut f: impl FnMut(usize, usize, &Node)) {
        for l in 1..=DEPTH {
            for s in 1..=1usize << (l - 1) {
                if let Some(n) = self.node(l, s) {
                    f(l, s, n);
                }
            }
        }
    }

    /// True if `p` lies closer than `radius_m` (metres) to any node's position (eq. 4.16).
    pub fn is_duplicate(&self, p: Point2, radius_m: f32) -> bool {
        self.nodes
            .iter()
            .any(|n| n.exists && n.has_position && n.position.distance(p) < radius_m)
    }

    /// `ins_tree(position1, position2)` under the pointer; `second = None` for a single waypoint
    /// (counted as "not new"). A second within `radius_m` of the first is the same vertex and counts
    /// as not new as well. At the deepest level nothing fits: treated as [`Insertion::Neither`].
    pub fn insert(&mut self, first: Point2, second: Option<Point2>, radius_m: f32) -> Insertion {
        let n1 = self.is_duplicate(first, radius_m);
        let n2 = match second {
            None => true,
            Some(p) => self.is_duplicate(p, radius_m) || (!n1 && p.distance(first) < radius_m),
        };
        let (level, sel) = (self.level as usize, self.sel as usize);
        if level == 0 || level >= DEPTH {
            self.set_status(IMPOSSIBLE);
            self.remove();
            return Insertion::Neither;
        }
        let fresh = |p: Point2| Node {
            position: p,
            status: UNCHECKED,
            has_position: true,
            exists: true,
        };
        let empty = Node {
            position: Point2::default(),
            status: IMPOSSIBLE,
            has_position: false,
            exists: true,
        };
        let (a, b) = (2 * sel - 1, 2 * sel);
        match (n1, n2, second) {
            (false, false, Some(p2)) => {
                self.set_status(TWO_LEFT);
                self.put(level + 1, a, fresh(first));
                self.put(level + 1, b, fresh(p2));
                self.move_to(level + 1, a);
                Insertion::Both
            }
            (false, _, _) => {
                self.set_status(ONE_LEFT);
                self.put(level + 1, a, fresh(first));
                self.put(level + 1, b, empty);
                self.move_to(level + 1, a);
                Insertion::First
            }
            (true, false, Some(p2)) => {
                self.set_status(ONE_LEFT);
                self.put(level + 1, a, empty);
                self.put(level + 1, b, fresh(p2));
                self.move_to(level + 1, b);
                Insertion::Second
            }
            (true, _, _) => {
                self.set_status(IMPOSSIBLE);
                self.put(level + 1, a, empty);
                self.put(level + 1, b, empty);
                self.remove();
                Insertion::Neither
            }
        }
    }

    fn put(&mut self, level: usize, sel: usize, node: Node) {
        if let Some(n) = self.slot(level, sel) {
            *n = node;
        }
    }

    fn move_to(&mut self, level: usize, sel: usize) {
        self.level = level as u8;
        self.sel = sel as u16;
    }

    /// Sets the status of the node under the pointer.
    pub fn set_status(&mut self, status: u8) {
        let (l, s) = self.pointer();
        if let Some(n) = self.slot(l, s) {
            n.status = status.min(IMPOSSIBLE);
        }
    }

    /// `remove_tree`: one level up (sel → sel/2 if even, (sel+1)/2 if odd) and the parent's status
    /// goes up by one (one more child ruled out). At the root there is no parent: the root itself
    /// becomes impossible.
    pub fn remove(&mut self) {
        if self.level <= 1 {
            self.set_status(IMPOSSIBLE);
            return;
        }
        self.level -= 1;
        self.sel = if self.sel % 2 == 1 {
            self.sel.div_ceil(2)
        } else {
            self.sel / 2
        };
        let (l, s) = self.pointer();
        if let Some(n) = self.slot(l, s) {
            n.status = (n.status + 1).min(IMPOSSIBLE);
        }
    }

    /// Case 2 of the main switch: move down to the one child still open. The thesis always takes
    /// 2·sel (the second child, the one left when the first failed); a one-child insertion may have
    /// left 2·sel−1 instead, so the open one is looked for, 2·sel first. False if none is open.
    pub fn descend(&mut self) -> bool {
        let (l, s) = self.pointer();
        if l == 0 || s == 0 {
            return false;
        }
        for child in [2 * s, 2 * s - 1] {
            let open = self
                .node(l + 1, child)
                .is_some_and(|n| n.has_position && n.status != IMPOSSIBLE);
            if open {
                self.move_to(l + 1, child);
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f32, y: f32) -> Point2 {
        Point2::new(x, y)
    }

    #[test]
    fn four_insertion_cases() {
        let mut t: Tree<4> = Tree::new();
        t.reset(p(0.0, -3.0));
        assert_eq!(t.pointer(), (1, 1));
        // Both new.
        assert_eq!(
            t.insert(p(1.0, 0.0), Some(p(-1.0, 0.0)), 0.2),
            Insertion::Both
        );
        assert_eq!(t.pointer(), (2, 1));
        assert_eq!(t.node(1, 1).unwrap().status, TWO_LEFT);
        assert_eq!(t.node(2, 1).unwrap().position, p(1.0, 0.0));
        assert_eq!(t.node(2, 2).unwrap().status, UNCHECKED);
        // Only the first new (second duplicates the root within 0.2 m).
        assert_eq!(
            t.insert(p(2.0, 1.0), Some(p(0.1, -2.9)), 0.2),
            Insertion::First
        );
        assert_eq!(t.pointer(), (3, 1));
        assert_eq!(t.node(2, 1).unwrap().status, ONE_LEFT);
        let ph = t.node(3, 2).unwrap();
        assert!(!ph.has_position && ph.status == IMPOSSIBLE);
        // Only the second new (first duplicates (2,2) at 0.15 m).
        assert_eq!(
            t.insert(p(-1.1, 0.1), Some(p(3.0, 2.0)), 0.2),
            Insertion::Second
        );
        assert_eq!(t.pointer(), (4, 2));
        assert_eq!(t.node(3, 1).unwrap().status, ONE_LEFT);
        assert_eq!(t.node(4, 1).unwrap().status, IMPOSSIBLE);
        assert_eq!(t.node(4, 2).unwrap().position, p(3.0, 2.0));
        assert_eq!(t.depth_used(), 4);
        // At the deepest level nothing is inserted: (4,2) dies and (3,1) loses its last child.
        assert_eq!(t.insert(p(4.0, 4.0), None, 0.2), Insertion::Neither);
        assert_eq!(t.pointer(), (3, 1));
        assert_eq!(t.node(4, 2).unwrap().status, IMPOSSIBLE);
        assert_eq!(t.node(3, 1).unwrap().status, IMPOSSIBLE);
    }

    #[test]
    fn neither_new_goes_up_and_exhaustion_is_impossible() {
        let mut t: Tree<4> = Tree::new();
        t.reset(p(0.0, 0.0));
        t.insert(p(1.0, 0.0), Some(p(-1.0, 0.0)), 0.2);
        // At (2,1): both candidates already in the tree (0.19 m away is still "the same").
        assert_eq!(
            t.insert(p(-1.19, 0.0), Some(p(0.0, 0.1)), 0.2),
            Insertion::Neither
        );
        assert_eq!(t.pointer(), (1, 1));
        assert_eq!(t.node(2, 1).unwrap().status, IMPOSSIBLE);
        assert_eq!(t.node(3, 1).unwrap().status, IMPOSSIBLE);
        assert_eq!(t.node(3, 2).unwrap().status, IMPOSSIBLE);
        // The root lost one of two: one left, and descending picks the open (2,2).
        assert_eq!(t.node(1, 1).unwrap().status, ONE_LEFT);
        assert!(!t.is_impossible());
        assert!(t.descend());
        assert_eq!(t.pointer(), (2, 2));
        // 0.21 m from a node is new.
        assert_eq!(t.insert(p(-1.21, 0.0), None, 0.2), Insertion::First);
        t.set_status(IMPOSSIBLE);
        t.remove();
        assert_eq!(t.pointer(), (2, 2));
        assert_eq!(t.node(2, 2).unwrap().status, IMPOSSIBLE);
        t.remove();
        assert_eq!(t.pointer(), (1, 1));
        assert!(t.is_impossible());
    }

    #[test]
    fn remove_tree_arithmetic() {
        let mut t: Tree<4> = Tree::new();
        t.reset(p(0.0, 0.0));
        for (level, sel, up) in [
            (4, 5, 3),
            (4, 6, 3),
            (3, 4, 2),
            (3, 3, 2),
            (2, 2, 1),
            (4, 8, 4),
            (4, 1, 1),
        ] {
            t.move_to(level, sel);
            t.set_status(UNCHECKED);
            t.put(
                level - 1,
                up,
                Node {
                    exists: true,
                    ..Node::default()
                },
            );
            t.remove();
            assert_eq!(t.pointer(), (level - 1, up), "from ({level},{sel})");
            assert_eq!(t.node(level - 1, up).unwrap().status, TWO_LEFT);
        }
        // Status saturates at 3.
        t.move_to(2, 1);
        for _ in 0..5 {
            t.move_to(2, 1);
            t.remove();
        }
        assert_eq!(t.node(1, 1).unwrap().status, IMPOSSIBLE);
    }

    #[test]
    fn new_tree_is_empty() {
        let t: Tree<4> = Tree::new();
        assert_eq!(t.pointer(), (0, 0));
        assert!(t.current().is_none());
        assert!(!t.is_impossible());
        assert_eq!(t.depth_used(), 0);
        // Operations on an empty tree do nothing (and do not panic).
        let mut t = t;
        assert!(!t.descend());
        t.remove();
        t.set_status(IMPOSSIBLE);
        assert_eq!(
            t.insert(Point2::new(1.0, 1.0), None, 0.2),
            Insertion::Neither
        );
        assert_eq!(t.pointer(), (0, 0));
        assert!(t.current().is_none());
    }

    proptest::proptest! {
        /// Any sequence of the main switch's operations keeps the pointer on a written node with a
        /// position, statuses within 0..=3 and children written in pairs.
        #[test]
        fn random_operations_keep_the_tree_consistent(ops in proptest::collection::vec((0u8..4, -40i32..40, -40i32..40, proptest::bool::ANY), 0..200)) {
            let mut t: Tree<4> = Tree::new();
            t.reset(p(0.0, 0.0));
            for (op, x, y, two) in ops {
                let (a, b) = (p(x as f32 * 0.1, y as f32 * 0.1), p(y as f32 * 0.1, x as f32 * 0.13));
                match op {
                    0 => {
                        t.insert(a, two.then_some(b), 0.2);
                    }
                    1 => {
                        if !t.descend() {
                            t.set_status(IMPOSSIBLE);
                            t.remove();
                        }
                    }
                    2 => t.remove(),
                    _ => {
                        t.set_status(IMPOSSIBLE);
                        t.remove();
                    }
                }
                let (l, s) = t.pointer();
                proptest::prop_assert!((1..=4).contains(&l) && s >= 1 && s <= 1 << (l - 1));
                proptest::prop_assert!(t.current().is_some_and(|n| n.has_position));
                t.for_each(|_, _, n| assert!(n.status <= IMPOSSIBLE));
                // Siblings are never written alone.
                for l in 2..=4 {
                    for s in (1..=1usize << (l - 1)).step_by(2) {
                        proptest::prop_assert_eq!(t.node(l, s).is_some(), t.node(l, s + 1).is_some());
                    }
                }
            }
        }
    }
}
