//! The numbers the paper publishes, as constants: the paper's data, cited, not our results.
//!
//! Source: M. Richtsfeld and M. Vincze, "Robotic Grasping of Unknown Objects", section 6
//! (Tables 1, 2 and 3). Percentages are stored as fractions 0..1. Every object was tested four
//! times ("every object was scanned four times in combination with another object"), so each
//! per-object rate is k/4.

/// The paper's citation, for reports.
pub const CITATION: &str = "M. Richtsfeld and M. Vincze, \"Robotic Grasping of Unknown Objects\", section 6";

/// Trials per object behind each of the paper's per-object rates.
pub const TRIALS_PER_OBJECT: u32 = 4;

/// The ten test objects in the paper's order (Fig. 11); the paper also spells Yippi "Yippy".
pub const OBJECTS: [&str; 10] = [
    "Dextro", "Yippi", "Snickers", "Cafemio", "Exotic", "Manner", "Maroni", "Cappy", "Smoothie", "Koala",
];

/// The object the paper includes as too large for the gripper (object no. 6).
pub const TOO_LARGE_OBJECT: &str = "Manner";

/// One row of Table 1: a planner step and its duration in the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTime {
    /// Key in `summary.json` `table1`.
    pub key: &'static str,
    /// The paper's row label.
    pub label: &'static str,
    /// Duration in the paper, seconds (3.2 GHz Pentium dual-core, C++/VTK).
    pub seconds: f64,
}

/// Table 1: duration of the calculation steps, seconds.
pub const TABLE1: [StepTime; 7] = [
    StepTime {
        key: "filter",
        label: "Filter (stereo data)",
        seconds: 14.0,
    },
    StepTime {
        key: "smooth",
        label: "Smooth (stereo data)",
        seconds: 4.0,
    },
    StepTime {
        key: "mesh",
        label: "Mesh generation",
        seconds: 58.81,
    },
    StepTime {
        key: "segmentation",
        label: "Segmentation",
        seconds: 2.0,
    },
    StepTime {
        key: "grasp_points",
        label: "Grasp point detection",
        seconds: 4.34,
    },
    StepTime {
        key: "grasp_angle",
        label: "Grasp angle",
        seconds: 380.63,
    },
    StepTime {
        key: "overall",
        label: "Overall",
        seconds: 463.78,
    },
];

/// The machine behind Table 1.
pub const TABLE1_MACHINE: &str = "PC with 3.2 GHz Pentium dual-core processor (C++, VTK)";

/// One row of Table 2: grasp points on the optimal grasp points, per modality (fractions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointsRow {
    /// Object number in the paper.
    pub no: u32,
    /// Object name.
    pub object: &'static str,
    /// Laser alone.
    pub laser: f64,
    /// Stereo alone.
    pub stereo: f64,
    /// Laser and stereo combined.
    pub both: f64,
}

/// Table 2: grasping rate of the objects on the pre-defined grasping points.
pub const TABLE2: [PointsRow; 10] = [
    PointsRow {
        no: 1,
        object: "Dextro",
        laser: 1.0,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 2,
        object: "Yippi",
        laser: 0.0,
        stereo: 0.0,
        both: 0.25,
    },
    PointsRow {
        no: 3,
        object: "Snickers",
        laser: 1.0,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 4,
        object: "Cafemio",
        laser: 0.5,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 5,
        object: "Exotic",
        laser: 1.0,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 6,
        object: "Manner",
        laser: 0.75,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 7,
        object: "Maroni",
        laser: 0.75,
        stereo: 0.5,
        both: 0.75,
    },
    PointsRow {
        no: 8,
        object: "Cappy",
        laser: 0.25,
        stereo: 0.75,
        both: 1.0,
    },
    PointsRow {
        no: 9,
        object: "Smoothie",
        laser: 1.0,
        stereo: 1.0,
        both: 1.0,
    },
    PointsRow {
        no: 10,
        object: "Koala",
        laser: 0.0,
        stereo: 1.0,
        both: 1.0,
    },
];

/// Table 2, overall row: (laser, stereo, both).
pub const TABLE2_OVERALL: (f64, f64, f64) = (0.625, 0.825, 0.90);

/// One row of Table 3: robot grasp success with combined data (fraction).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotRow {
    /// Object number in the paper.
    pub no: u32,
    /// Object name.
    pub object: &'static str,
    /// Grasp rate: grasped, lifted and held.
    pub rate: f64,
}

/// Table 3: successful grasps with the robot from combined laser and stereo clouds.
pub const TABLE3: [RobotRow; 10] = [
    RobotRow {
        no: 1,
        object: "Dextro",
        rate: 1.0,
    },
    RobotRow {
        no: 2,
        object: "Yippi",
        rate: 0.75,
    },
    RobotRow {
        no: 3,
        object: "Snickers",
        rate: 1.0,
    },
    RobotRow {
        no: 4,
        object: "Cafemio",
        rate: 1.0,
    },
    RobotRow {
        no: 5,
        object: "Exotic",
        rate: 1.0,
    },
    RobotRow {
        no: 6,
        object: "Manner",
        rate: 0.0,
    },
    RobotRow {
        no: 7,
        object: "Maroni",
        rate: 0.75,
    },
    RobotRow {
        no: 8,
        object: "Cappy",
        rate: 1.0,
    },
    RobotRow {
        no: 9,
        object: "Smoothie",
        rate: 1.0,
    },
    RobotRow {
        no: 10,
        object: "Koala",
        rate: 1.0,
    },
];

/// Table 3, overall.
pub const TABLE3_OVERALL: f64 = 0.85;

/// Table 3 without Manner, as the text prints it (95 %; the mean of the nine other rows is
/// 8.5/9 = 94.4 %, so the paper rounded up).
pub const TABLE3_OVERALL_WITHOUT_TOO_LARGE: f64 = 0.95;

/// The paper's Table 2 row of `object`, if it is one of the ten.
pub fn table2_row(object: &str) -> Option<&'static PointsRow> {
    TABLE2.iter().find(|r| r.object == object)
}

/// The paper's Table 3 rate of `object`, if it is one of the ten.
pub fn table3_rate(object: &str) -> Option<f64> {
    TABLE3.iter().find(|r| r.object == object).map(|r| r.rate)
}

/// The paper's Table 1 duration of step `key`, seconds.
pub fn table1_seconds(key: &str) -> Option<f64> {
    TABLE1.iter().find(|s| s.key == key).map(|s| s.seconds)
}

/// The paper's object number of `object` (1..=10), if it is one of the ten.
pub fn object_number(object: &str) -> Option<u32> {
    OBJECTS.iter().position(|o| *o == object).map(|i| i as u32 + 1)
}

/// Whether `names` are exactly the paper's ten objects (each at least once, no other): only then
/// is a campaign's overall rate comparable with the paper's overall rates.
pub fn are_the_papers_objects<'a>(names: impl Iterator<Item = &'a String>) -> bool {
    let set: std::collections::BTreeSet<&str> = names.map(String::as_str).collect();
    set.len() == OBJECTS.len() && OBJECTS.iter().all(|o| set.contains(o))
}

/// Object names in the paper's order first, then the others alphabetically, without repeats.
pub fn ordered_objects<'a>(names: impl Iterator<Item = &'a String>) -> Vec<String> {
    let set: std::collections::BTreeSet<&String> = names.collect();
    let mut ordered: Vec<String> = OBJECTS
        .iter()
        .filter(|o| set.iter().any(|s| s.as_str() == **o))
        .map(|o| o.to_string())
        .collect();
    ordered.extend(set.into_iter().filter(|s| object_number(s).is_none()).cloned());
    ordered
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean(v: impl Iterator<Item = f64>) -> f64 {
        let v: Vec<f64> = v.collect();
        v.iter().sum::<f64>() / v.len() as f64
    }

    #[test]
    fn overall_rows_are_the_means_of_the_object_rows() {
        assert!((mean(TABLE2.iter().map(|r| r.laser)) - TABLE2_OVERALL.0).abs() < 1e-12);
        assert!((mean(TABLE2.iter().map(|r| r.stereo)) - TABLE2_OVERALL.1).abs() < 1e-12);
        assert!((mean(TABLE2.iter().map(|r| r.both)) - TABLE2_OVERALL.2).abs() < 1e-12);
        assert!((mean(TABLE3.iter().map(|r| r.rate)) - TABLE3_OVERALL).abs() < 1e-12);
        let without = mean(
            TABLE3
                .iter()
                .filter(|r| r.object != TOO_LARGE_OBJECT)
                .map(|r| r.rate),
        );
        assert!((without - 8.5 / 9.0).abs() < 1e-12);
        assert!((without - TABLE3_OVERALL_WITHOUT_TOO_LARGE).abs() < 0.01);
    }

    #[test]
    fn table1_steps_sum_to_overall() {
        let steps: f64 = TABLE1
            .iter()
            .filter(|s| s.key != "overall")
            .map(|s| s.seconds)
            .sum();
        assert!((steps - table1_seconds("overall").unwrap()).abs() < 1e-9);
    }

    #[test]
    fn rows_follow_the_object_order_and_are_multiples_of_a_quarter() {
        for (i, (r2, r3)) in TABLE2.iter().zip(TABLE3.iter()).enumerate() {
            assert_eq!(r2.object, OBJECTS[i]);
            assert_eq!(r3.object, OBJECTS[i]);
            assert_eq!(object_number(r2.object), Some(i as u32 + 1));
            for rate in [r2.laser, r2.stereo, r2.both, r3.rate] {
                let k = rate * TRIALS_PER_OBJECT as f64;
                assert!((k - k.round()).abs() < 1e-12);
            }
        }
    }
}
