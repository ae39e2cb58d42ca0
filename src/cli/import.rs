//! `planner import commonroad X.xml --out x.toml`: a CommonRoad scenario as scenario TOML.

use std::path::PathBuf;

use clap::{Args, Subcommand};

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// A CommonRoad scenario (2018b or 2020a XML) as scenario TOML: lanelets as lanes, obstacles as
    /// agents, the planning problem as the ego with its goal and route.
    Commonroad(CommonRoadArgs),
}

#[derive(Debug, Args)]
pub struct CommonRoadArgs {
    /// The CommonRoad XML file.
    pub file: PathBuf,
    /// The TOML file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Config file (TOML): `[commonroad] vehicle_type` sets the ego vehicle.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(c: &ImportCommand) -> anyhow::Result<()> {
    match c {
        ImportCommand::Commonroad(a) => {
            let cfg = super::load_config(a.config.as_deref())?;
            let (text, notes) = planner::io::scenario::commonroad_to_toml(&a.file, &cfg.commonroad)?;
            for n in notes {
                eprintln!("note: {}: {n}", a.file.display());
            }
            if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
                super::ensure_dir(&dir.to_path_buf())?;
            }
            super::write(&a.out, &text)?;
            println!("wrote {}", a.out.display());
            Ok(())
        }
    }
}
