//! Real-time factor of the simulator alone on ground it has never seen: the robot drives straight down a
//! 200 m row for 60 simulated seconds with the camera at 30 Hz (640×480), physics at 200 Hz and scoring on, so
//! every texture tile is generated on the way (the honest case for a first pass over a field).
//!
//! `cargo run --release -p rowpilot-sim --example rtf`

use rowpilot_sim::{FieldSpec, Sim, WheelCommand, load_robot};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut field = FieldSpec {
        row_length_m: 200.0,
        beds: 1,
        ..FieldSpec::preset("carrot")?
    };
    if std::env::var("RTF_NO_SHADOW").is_ok() {
        field.lighting.robot_shadow = false;
    }
    let mut sim = Sim::new(load_robot("dogmatix")?, &field, 1)?;
    sim.set_following(true);
    let mut img = sim.image_buffer();
    let (sim_s, rate) = (60.0, 30.0);
    let t0 = std::time::Instant::now();
    for _ in 0..(sim_s * rate) as usize {
        sim.step(
            WheelCommand {
                left_rad_s: 1.11,
                right_rad_s: 1.11,
            },
            1.0 / rate,
        );
        sim.render(&mut img);
    }
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{sim_s} s simulated in {wall:.2} s: RTF {:.1} (camera {rate} Hz 640x480, physics 200 Hz, scoring on; {} tiles generated; drove {:.1} m)",
        sim_s / wall,
        sim.tiles_generated(),
        sim.pose().x
    );
    Ok(())
}
