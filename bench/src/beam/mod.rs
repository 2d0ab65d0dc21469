//! The real beam of the RS400: cone, sub-rays, return power, detection, noise.
