//! poredem-micro: under construction.
