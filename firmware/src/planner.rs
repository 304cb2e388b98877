//! The local planning algorithm of §2.2 (Steps 1–5) as a state machine.
