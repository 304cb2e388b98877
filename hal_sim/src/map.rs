//! Occupancy maps: the no_std grid the world queries, and (with `std`) ROS map_server and MovingAI loaders.
