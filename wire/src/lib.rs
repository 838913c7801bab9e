//! dgui-wire: the byte formats dgui reads from other processes and devices. Each parser is
//! a pure function over a byte slice that reports what it rejected instead of panicking,
//! so the fuzz targets (`fuzz/`) and the appliance run the very same code.

pub mod control;
pub mod mpegts;
pub mod rtp;
pub mod rtsp;
pub mod tobii;
