"""The reflectometer: the wire protocol, the driver, scan plans, acquisition and the simulator."""
