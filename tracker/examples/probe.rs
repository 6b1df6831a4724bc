//! probe
use mts_hal::SutureNeedle;
use needle_tracker::synth::{self, Scene};
fn main() {
    let cal = synth::report_rig();
    let needle = SutureNeedle::default();
    let truth = synth::random_pose(4);
    let f = synth::render(&cal, &Scene::new(truth, 4)).unwrap();
    for p in needle.sample(10) {
        let q = cal.left.project(&(truth * p)).unwrap();
        println!("{:.1} {:.1} {:?} z {:.3}", q.x, q.y, f.left.pixel(q.x.round() as u32, q.y.round() as u32), (truth*p).z);
    }
}
