//! poredem-geometry: under construction.
