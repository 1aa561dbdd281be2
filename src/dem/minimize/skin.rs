//! The Verlet skin of the minimiser's neighbor list, set by how long its lists live.
//!
//! A list holds every pair closer than the sum of the radii plus the skin, and must be rebuilt
//! once any pair may have closed that margin: twice the largest non-affine move since the build
//! plus the strain since the build times the largest cut-off (`NeighborList::allowed_displacement`).
//! Two stretches of a minimisation close it within one or two evaluations at the dynamics'
//! skin of 0.3 σ: the compression of the dilute start, whose strain steps are capped at
//! `δ_max D_min / D_max` so that every step spends the skin of the pairs of the largest
//! particle, and packings that are nearly all rattlers (3d β ≤ 3), whose free particles the
//! quasi-Newton history carries across their cages. There the builds are most of the run: 3d
//! β = 2.5, λ = 200, N = 35,353 rebuilt its list at 5,017 of 7,458 evaluations, 53 of its 90 s.
//! A larger skin makes a list live longer at the price of listing more pairs, which costs
//! little where few particles touch and much in a dense backbone, where a list at 0.3 σ already
//! lives about a hundred evaluations. So the skin follows the lifetimes of the lists: a list
//! that expired within [`GROW_BELOW`] evaluations is rebuilt with a skin [`FACTOR`] larger (up
//! to the ceiling and to what the cell allows), and one above the floor that has lived
//! [`SHRINK_AFTER`] evaluations is rebuilt smaller at once.
//!
//! The decisions read counts (evaluations between builds), never timings, so a run is the same
//! on any machine and thread count and resumes bit for bit. The forces do not depend on the skin
//! (every overlapping pair is listed either way); the order of the pairs in a row does, so runs
//! with different skins agree to round-off and then follow their own paths.

/// A list that expired within this many evaluations is rebuilt with a larger skin.
pub const GROW_BELOW: u64 = 4;
/// A list above the floor that has lived this many evaluations is rebuilt with a smaller skin.
pub const SHRINK_AFTER: u64 = 32;
/// The ratio between successive skins.
pub const FACTOR: f64 = 1.5;
/// The share of the room the cell leaves (half its smallest width less the largest diameter)
/// that the skin may take: a cell that shrinks between builds must still fit the list.
const ROOM_SHARE: f64 = 0.9;

/// The skin's bounds and its rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinControl {
    /// The smallest skin (the user's `--skin`).
    pub floor: f64,
    /// The largest skin (`--skin-max`, never below the floor).
    pub ceiling: f64,
}

impl SkinControl {
    pub fn new(floor: f64, ceiling: f64) -> Self {
        SkinControl {
            floor,
            ceiling: ceiling.max(floor),
        }
    }

    /// The skin of the list built when the one of skin `skin` expired after `lifetime`
    /// evaluations.
    pub fn after_expiry(&self, skin: f64, lifetime: u64) -> f64 {
        if lifetime < GROW_BELOW {
            (skin * FACTOR).min(self.ceiling)
        } else {
            skin
        }
    }

    /// The smaller skin a list of skin `skin` that is still valid after `lifetime` evaluations
    /// is rebuilt with now, if any.
    pub fn shrink(&self, skin: f64, lifetime: u64) -> Option<f64> {
        (skin > self.floor && lifetime >= SHRINK_AFTER).then(|| (skin / FACTOR).max(self.floor))
    }

    /// `skin` held to a share of the widest skin the cell allows (`widest`, from
    /// [`crate::neighbor::widest_skin`]), never below the floor: a cell too small for that is
    /// the list's own error to report.
    pub fn fit(&self, skin: f64, widest: f64) -> f64 {
        skin.min(ROOM_SHARE * widest).max(self.floor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_lived_lists_grow_the_skin_up_to_the_ceiling() {
        let c = SkinControl::new(0.3, 3.0);
        let mut s = 0.3;
        let mut steps = 0;
        while s < c.ceiling {
            let next = c.after_expiry(s, 1);
            assert!(next > s);
            s = next;
            steps += 1;
        }
        assert_eq!(s, 3.0);
        // 0.3 · 1.5⁶ = 3.4 is the first above the ceiling
        assert_eq!(steps, 6);
        assert_eq!(c.after_expiry(s, 1), 3.0);
        // a list that lived long enough keeps its skin at expiry
        assert_eq!(c.after_expiry(1.2, GROW_BELOW), 1.2);
    }

    #[test]
    fn long_lived_lists_shrink_the_skin_to_the_floor_only() {
        let c = SkinControl::new(0.3, 3.0);
        assert_eq!(c.shrink(3.0, SHRINK_AFTER - 1), None);
        assert_eq!(c.shrink(3.0, SHRINK_AFTER), Some(2.0));
        assert_eq!(c.shrink(0.4, SHRINK_AFTER), Some(0.3));
        assert_eq!(c.shrink(0.3, 1000), None);
    }

    #[test]
    fn a_ceiling_below_the_floor_holds_the_skin_fixed() {
        // summaries and checkpoints of runs before the skin adapted carry a ceiling of 0
        let c = SkinControl::new(0.3, 0.0);
        assert_eq!(c.after_expiry(0.3, 1), 0.3);
        assert_eq!(c.shrink(0.3, 1000), None);
    }

    #[test]
    fn the_cell_caps_the_skin_but_never_below_the_floor() {
        let c = SkinControl::new(0.3, 3.0);
        // room: half width 12 less D_max 10 = 2, of which 90 % may be skin
        assert!((c.fit(3.0, 2.0) - 1.8).abs() < 1e-12);
        assert_eq!(c.fit(1.0, 2.0), 1.0);
        assert_eq!(c.fit(3.0, 0.1), 0.3);
    }
}
