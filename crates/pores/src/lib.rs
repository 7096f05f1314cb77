//! poredem-pores: under construction.
