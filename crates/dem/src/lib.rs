//! poredem-dem: under construction.
