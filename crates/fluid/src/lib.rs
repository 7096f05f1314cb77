//! poredem-fluid: under construction.
