//! The stereo-to-laser registration on the 20 paper scenes, old and new ways, on the same clouds:
//! for each scene the laser and the stereo cloud are sensed once (as `graspsim scan --sensor both`
//! does), with the lab's former fixed calibration error and with the error the paper campaign
//! draws for the scene (campaign seed 2009, repetition 0), then registered with
//! - `old`: no table reference, a degenerate problem rejected (the registration before),
//! - `new`: [`SensorSettings::default`] (table reference, degenerate motions constrained).
//!
//! Prints one line per scene, error and variant: ICP's status and the residual (displacement of
//! the table centre, mm, and rotation, degrees) of the stereo part after the applied correction.
//!
//! `cargo run --release --example icp_paper_scenes`

use graspsim::campaign::seed::calibration_seed;
use graspsim::exec::robot_trial::TrialSettings;
use graspsim::exec::settle::settled_data;
use graspsim::sensor::Modality;
use graspsim::sensor::acquire::{SensorSettings, acquire, fuse_registration, lab_stereo};
use graspsim::world::{CalibrationComponent, CalibrationError, Models, Scene};

fn main() -> anyhow::Result<()> {
    let models = Models::load(&graspsim::world::default_models_dir())?;
    let new = SensorSettings::default();
    let mut old = SensorSettings::default();
    old.icp.constrain_degenerate = false;
    old.icp_table_reference = false;
    let fixed = CalibrationError {
        translation_mm: [4.0, -3.0, 2.5],
        rotation_deg: [0.4, -0.3, 0.25],
        component: CalibrationComponent::Bad,
    };
    let mut stereo = lab_stereo(&models, &new)?;
    let home = TrialSettings::default().home_q;
    println!("scene error component shift_mm variant status residual_mm residual_deg reason");
    for i in 1..=20 {
        let name = format!("s{i:02}");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/paper/{name}.toml"));
        let scene = Scene::load(&path, &models.library, &models.world)?;
        let compiled = models.compile(&scene)?;
        let drawn = models
            .world
            .draw_calibration_error(calibration_seed(2009, &format!("paper/{name}"), 0));
        for (label, error) in [("fixed", fixed), ("drawn", drawn)] {
            let mut sense = |modality| -> anyhow::Result<_> {
                let mut data = settled_data(&compiled, &home, 0.3)?;
                Ok(acquire(
                    &models,
                    &compiled,
                    &mut data,
                    modality,
                    1,
                    &error,
                    &new,
                    &mut stereo,
                    false,
                )?)
            };
            let laser = sense(Modality::Laser)?;
            let cam = sense(Modality::Stereo)?;
            let a = cam.stereo_frame_error.expect("stereo frame");
            for (variant, settings) in [("old", &old), ("new", &new)] {
                let (r, _) = fuse_registration(&cam.cloud, &laser.cloud, &a, 1.0, settings);
                println!(
                    "{name} {label} {:?} {:.1} {variant} {} {:.1} {:.2} {}",
                    error.component,
                    r.calibration_shift_mm,
                    r.status.as_str(),
                    r.residual_mm,
                    r.residual_deg,
                    if r.reason.is_empty() { "-" } else { &r.reason }
                );
            }
        }
    }
    Ok(())
}
