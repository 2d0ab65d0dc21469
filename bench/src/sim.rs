//! Open-loop simulation: fly the scene on the internal autopilot and fire the sensor.
