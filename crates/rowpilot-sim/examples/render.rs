//! Render one camera image of a field: `cargo run --release -p rowpilot-sim --example render -- carrot out.png [robot] [seed]`.
//! `POSE=x,y,yaw` starts the robot there (world frame) instead of before the first row.

use rowpilot_sim::{FieldSpec, Sim, WheelCommand, load_robot};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let field = FieldSpec::from_name_or_path(args.get(1).map(String::as_str).unwrap_or("carrot"))?;
    let out = args.get(2).cloned().unwrap_or_else(|| "render.png".into());
    let robot = load_robot(args.get(3).map(String::as_str).unwrap_or("dogmatix"))?;
    let seed = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut options = rowpilot_sim::SimOptions::default();
    if let Ok(n) = std::env::var("NOISE") {
        options.camera.noise = n.parse()?;
    }
    let start = match std::env::var("POSE") {
        Ok(p) => {
            let v: Vec<f64> = p
                .split(',')
                .map(|x| x.trim().parse())
                .collect::<Result<_, _>>()?;
            (v.len() == 3).then(|| rowpilot_core::Pose2::new(v[0], v[1], v[2]))
        }
        Err(_) => None,
    };
    let drive_steps = if start.is_some() { 10 } else { 200 };
    let mut sim = Sim::with_options(robot, &field, seed, options, start)?;
    // Drive 2 m into the field.
    for _ in 0..drive_steps {
        sim.step(
            WheelCommand {
                left_rad_s: 1.0,
                right_rad_s: 1.0,
            },
            0.05,
        );
    }
    let mut img = sim.image_buffer();
    let t = std::time::Instant::now();
    sim.render(&mut img);
    let first = t.elapsed();
    sim.render(&mut img);
    let t = std::time::Instant::now();
    for _ in 0..10 {
        sim.render(&mut img);
    }
    let t10 = t.elapsed() / 10;
    println!(
        "render: first {:.2} ms (generates {} tiles), then {:.2} ms",
        first.as_secs_f64() * 1e3,
        sim.tiles_generated(),
        t10.as_secs_f64() * 1e3
    );
    let (w, h) = sim.image_size();
    image::save_buffer(&out, &img, w as u32, h as u32, image::ColorType::Rgb8)?;
    println!("pose {:?} truth {:?}", sim.pose(), sim.truth());
    Ok(())
}
