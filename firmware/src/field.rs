//! Gradient of the potential and the streamline tracer from q_s to q_p.
