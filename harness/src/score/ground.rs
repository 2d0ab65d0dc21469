//! The ground pass: the first tick whose vehicle reference point is below the
//! ground (the terrain's surface, or the plane z = 0 outside it) is a contact,
//! found by the same `skybench::world::query::Ground` the loop's contact test
//! asks, on the same positions, so `skybench score` agrees with the run. A hull
//! merely touching the terrain is the exact queries' and sweeps' to find.

use skybench::world::query::Ground;

use super::ContactSource;
use super::tally::Tally;
use super::track::Track;

/// Takes the first tick below `ground` as a contact.
pub(super) fn touch_ground(track: &Track<'_>, ground: &Ground, tally: &mut Tally) {
    // Only the first tick matters: the tally keeps the earliest contact.
    if let Some((k, b)) = track
        .samples
        .iter()
        .enumerate()
        .find_map(|(k, s)| ground.below(&s.position).map(|b| (k, b)))
    {
        tally.touch(track.t_s(k), b.index, k, ContactSource::Tick);
    }
}
