//! Pictures: a small RGB raster with text, and the plots drawn on it.

pub mod chart;
pub mod paraview;
pub mod plot;
pub mod raster;
pub mod render;
pub mod spacetime;
pub mod vtk;
