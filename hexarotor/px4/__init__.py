"""PX4 as its users fly it: its parameters (QGroundControl `.params` files and the parameters inside a ULog), its
flight logs, and the replay that checks the testbed's PX4 loops (hexarotor.controllers.px4) against PX4's own
logged outputs."""
