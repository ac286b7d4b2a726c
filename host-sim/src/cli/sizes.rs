//! `rota-sim sizes`: the firmware's fixed memory, as laid out by this build (bytes).

/// Prints one row per structure and the total with the default planner.
pub fn print() {
    use rota_firmware::controller::{Controller, Maps};
    use rota_firmware::plan::clearway::ClearwayPlanner;
    use rota_firmware::plan::thesis::ThesisPlanner;
    use std::mem::size_of;
    let rows = [
        (
            "Maps (occupancy grid 1001x1001 + clearance grid 251x251)",
            size_of::<Maps>(),
        ),
        (
            "ClearwayPlanner (A* state, route)",
            size_of::<ClearwayPlanner>(),
        ),
        (
            "ThesisPlanner (dilation, tree, skeleton window)",
            size_of::<ThesisPlanner>(),
        ),
        (
            "Controller (drivers, estimator, navigator; borrows the above)",
            size_of::<Controller<'static, ClearwayPlanner>>(),
        ),
    ];
    for (name, bytes) in rows {
        println!("{bytes:>10}  {name}");
    }
    let total = size_of::<Maps>()
        + size_of::<ClearwayPlanner>()
        + size_of::<Controller<'static, ClearwayPlanner>>();
    println!("{total:>10}  total with the default (clearway) planner");
}
