//! `dgui print-layout`: the configured interface laid out at true size on paper, for
//! printing on cardstock — PNG (raster at a DPI), SVG (vector, mm) or PDF.

pub mod geom;
pub mod pack;
pub mod pdf;
pub mod png;
pub mod raster;
pub mod sheet;
pub mod svg;
