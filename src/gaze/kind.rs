//! Which eye tracker the glasses are: `[glasses] kind`, `dgui sim-glasses --kind`.

#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum GlassesKind {
    /// Tobii Pro Glasses 2: gaze JSON over UDP :49152, scene video MPEG-TS or RTSP :8554.
    #[default]
    Tobii,
    /// Pupil Labs Neon (Companion app Real-Time API): REST :8080, RTSP :8086.
    Neon,
}

impl GlassesKind {
    pub const NAMES: [&'static str; 2] = ["tobii", "neon"];

    pub fn name(self) -> &'static str {
        match self {
            GlassesKind::Tobii => "tobii",
            GlassesKind::Neon => "neon",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "tobii" => Some(GlassesKind::Tobii),
            "neon" => Some(GlassesKind::Neon),
            _ => None,
        }
    }
}
