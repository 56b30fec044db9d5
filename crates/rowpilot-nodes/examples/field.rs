//! `cargo run --release -p rowpilot-nodes --example field -- [field] [robot] [seed]`: a whole field run, report on stdout.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let field_name = a.get(1).cloned().unwrap_or_else(|| "carrot".into());
    let field = rowpilot_sim::FieldSpec::from_name_or_path(&field_name).unwrap();
    let config = rowpilot_nodes::RunConfig {
        vision: rowpilot_nodes::nodes::VisionConfig::for_field(&field),
        field,
        field_name,
        robot: a.get(2).cloned().unwrap_or_else(|| "dogmatix".into()),
        seed: a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1),
        ..Default::default()
    };
    let r = rowpilot_nodes::run(
        &config,
        &mut |f, t| eprint!("\r{:5.1} % t = {t:6.1} s", f * 100.0),
        &|| false,
    )
    .unwrap();
    eprintln!();
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
}
