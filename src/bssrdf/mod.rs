//! bssrdf
