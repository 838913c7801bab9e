//! Fiducial markers: which dictionary (every predefined ArUco dictionary and the AprilTag
//! families OpenCV 4.6 ships), and each marker's printed side length.

use std::collections::BTreeMap;

/// OpenCV's predefined dictionaries (values are OpenCV's `PREDEFINED_DICTIONARY_NAME`):
/// ArUco 4×4 … 7×7 in 50 … 1000 ids, the original ArUco set, and the AprilTag families.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum ArucoDict {
    D4x4_50 = 0,
    D4x4_100 = 1,
    D4x4_250 = 2,
    D4x4_1000 = 3,
    D5x5_50 = 4,
    D5x5_100 = 5,
    D5x5_250 = 6,
    D5x5_1000 = 7,
    D6x6_50 = 8,
    D6x6_100 = 9,
    D6x6_250 = 10,
    D6x6_1000 = 11,
    D7x7_50 = 12,
    D7x7_100 = 13,
    D7x7_250 = 14,
    D7x7_1000 = 15,
    Original = 16,
    April16h5 = 17,
    April25h9 = 18,
    April36h10 = 19,
    April36h11 = 20,
}

const ALL: [(ArucoDict, &str); 21] = [
    (ArucoDict::D4x4_50, "DICT_4X4_50"),
    (ArucoDict::D4x4_100, "DICT_4X4_100"),
    (ArucoDict::D4x4_250, "DICT_4X4_250"),
    (ArucoDict::D4x4_1000, "DICT_4X4_1000"),
    (ArucoDict::D5x5_50, "DICT_5X5_50"),
    (ArucoDict::D5x5_100, "DICT_5X5_100"),
    (ArucoDict::D5x5_250, "DICT_5X5_250"),
    (ArucoDict::D5x5_1000, "DICT_5X5_1000"),
    (ArucoDict::D6x6_50, "DICT_6X6_50"),
    (ArucoDict::D6x6_100, "DICT_6X6_100"),
    (ArucoDict::D6x6_250, "DICT_6X6_250"),
    (ArucoDict::D6x6_1000, "DICT_6X6_1000"),
    (ArucoDict::D7x7_50, "DICT_7X7_50"),
    (ArucoDict::D7x7_100, "DICT_7X7_100"),
    (ArucoDict::D7x7_250, "DICT_7X7_250"),
    (ArucoDict::D7x7_1000, "DICT_7X7_1000"),
    (ArucoDict::Original, "DICT_ARUCO_ORIGINAL"),
    (ArucoDict::April16h5, "DICT_APRILTAG_16h5"),
    (ArucoDict::April25h9, "DICT_APRILTAG_25h9"),
    (ArucoDict::April36h10, "DICT_APRILTAG_36h10"),
    (ArucoDict::April36h11, "DICT_APRILTAG_36h11"),
];

impl ArucoDict {
    pub fn from_name(s: &str) -> Option<Self> {
        let s = s.trim();
        ALL.iter()
            .find(|(_, n)| n.eq_ignore_ascii_case(s))
            .map(|(d, _)| *d)
    }
    pub fn name(self) -> &'static str {
        ALL[self as usize].1
    }
    pub fn names() -> impl Iterator<Item = &'static str> {
        ALL.iter().map(|(_, n)| *n)
    }
    /// OpenCV's numeric id for `getPredefinedDictionary`.
    pub fn opencv_id(self) -> i32 {
        self as i32
    }
    /// Data bits per side (the printed marker is this plus a one-cell black border each side).
    pub fn bits(self) -> u32 {
        match self as u8 {
            0..=3 => 4,
            4..=7 => 5,
            8..=11 => 6,
            12..=15 => 7,
            16 => 5,
            17 => 4,
            18 => 5,
            _ => 6,
        }
    }
    pub fn is_apriltag(self) -> bool {
        self as u8 >= ArucoDict::April16h5 as u8
    }
    /// Cells across the printed black square, border included.
    pub fn cells(self) -> u32 {
        self.bits() + 2
    }
    pub fn len(self) -> u32 {
        // The AprilTag counts are the families' code lists as OpenCV 4.6 holds them.
        match self {
            ArucoDict::Original => 1024,
            ArucoDict::April16h5 => 30,
            ArucoDict::April25h9 => 35,
            ArucoDict::April36h10 => 2320,
            ArucoDict::April36h11 => 587,
            d => [50, 100, 250, 1000][(d as usize) % 4],
        }
    }
    pub fn is_empty(self) -> bool {
        false
    }
}

/// The printed markers: one dictionary, a default side length, optional per-id sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerSpec {
    pub dictionary: ArucoDict,
    /// Side of the black square in metres (the white quiet zone around it is not included).
    pub side_m: f64,
    pub side_by_id: BTreeMap<u32, f64>,
}

impl Default for MarkerSpec {
    /// The authors' markers: DICT_4X4, 40 mm (their range was 35–44 mm).
    fn default() -> Self {
        MarkerSpec {
            dictionary: ArucoDict::D4x4_50,
            side_m: 0.040,
            side_by_id: BTreeMap::new(),
        }
    }
}

impl MarkerSpec {
    pub fn side_of(&self, id: u32) -> f64 {
        self.side_by_id.get(&id).copied().unwrap_or(self.side_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dictionary_names_roundtrip_and_sizes() {
        for n in ArucoDict::names() {
            assert_eq!(ArucoDict::from_name(n).unwrap().name(), n);
        }
        assert_eq!(
            ArucoDict::from_name("dict_4x4_50"),
            Some(ArucoDict::D4x4_50)
        );
        assert_eq!(ArucoDict::D4x4_50.len(), 50);
        assert_eq!(ArucoDict::D6x6_1000.len(), 1000);
        assert_eq!(ArucoDict::D4x4_250.cells(), 6);
        assert_eq!(ArucoDict::D7x7_100.bits(), 7);
        assert_eq!(ArucoDict::April36h11.bits(), 6);
        assert_eq!(ArucoDict::April16h5.bits(), 4);
        assert_eq!(
            ArucoDict::from_name("DICT_APRILTAG_36H11"),
            Some(ArucoDict::April36h11)
        );
        for (i, n) in ArucoDict::names().enumerate() {
            assert_eq!(ArucoDict::from_name(n).unwrap().opencv_id(), i as i32);
        }
    }
}
