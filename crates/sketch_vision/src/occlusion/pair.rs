//! The side of a partial occlusion across the two images: where one image has no evidence for
//! the side, the other image's measured occluder names it.
//!
//! An occluder in the left image's first columns (or the right image's last) has no partner
//! in the other image, so its cells fail without being seen as nearer: the target's cells are
//! then all boundary cells, no occluder is connected to them, and the side of a partial
//! occlusion the pixels find comes only from where their hidden pixels lie (a few pixels
//! either side of the visible ones). The other camera, 0.1 m aside, sees the same obstacle
//! extend the same way past the target, and there it is measured.

use super::judge::OcclusionResult;
use crate::status::Appearance;

/// Whether `r` is a partial occlusion whose side has no evidence in its own image: no hidden
/// cell left or right of the centre and no nearer region connected to the hidden cells.
fn side_unsupported(r: &OcclusionResult) -> bool {
    matches!(
        r.appearance,
        Appearance::LeftOccluded | Appearance::RightOccluded
    ) && r.occluder_reach.is_none()
        && r.hidden_left + r.hidden_right <= 0.0
}

/// The side `this` takes from `other` (the same frame's other image): the other's partial
/// appearance when `this` is partial with an unsupported side and the other's occluder was
/// measured (its reach known); else `None`.
pub fn side_from_other(this: &OcclusionResult, other: &OcclusionResult) -> Option<Appearance> {
    let partial = matches!(
        other.appearance,
        Appearance::LeftOccluded | Appearance::RightOccluded
    );
    (side_unsupported(this) && partial && other.occluder_reach.is_some())
        .then_some(other.appearance)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(appearance: Appearance, reach: Option<[f64; 2]>, hidden: f64) -> OcclusionResult {
        OcclusionResult {
            appearance,
            cells: Vec::new(),
            matched: 0,
            mismatched: 0,
            occluder: 0,
            visible_fraction: 0.1,
            hidden_left: hidden,
            hidden_right: 0.0,
            occluder_reach: reach,
            neighbour_matched: false,
            centre_column_px: 20.0,
            position_fraction: 0.1,
            disparity_px: 27.0,
            visible_columns: None,
            plain_in_band: false,
        }
    }

    #[test]
    fn an_unsupported_side_takes_the_other_images_measured_one() {
        let edge = result(Appearance::LeftOccluded, None, 0.0);
        let measured = result(Appearance::RightOccluded, Some([0.0, 2.7]), 3.0);
        assert_eq!(
            side_from_other(&edge, &measured),
            Some(Appearance::RightOccluded)
        );
        // The measured side itself stands, and so does one with hidden cells of its own.
        assert_eq!(side_from_other(&measured, &edge), None);
        let own = result(Appearance::LeftOccluded, None, 2.0);
        assert_eq!(side_from_other(&own, &measured), None);
        // Nothing to take from an other image without a measured occluder, or not partial.
        let unmeasured = result(Appearance::RightOccluded, None, 3.0);
        assert_eq!(side_from_other(&edge, &unmeasured), None);
        let whole = result(Appearance::NoOcclusion, Some([1.0, 2.0]), 0.0);
        assert_eq!(side_from_other(&edge, &whole), None);
        let not_partial = result(Appearance::CompletelyOccluded, None, 0.0);
        assert_eq!(side_from_other(&not_partial, &measured), None);
    }
}
