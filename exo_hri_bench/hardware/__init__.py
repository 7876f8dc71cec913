"""The exo's four joints on a real actuator SDK (opensourceleg): the bridge file that names each
joint's actuator, the :class:`~exo_hri_bench.device.protocol.ExoDevice` over the SDK's actuator
objects, and the reverse — simulated actuators that implement the SDK's actuator interface on this
project's plant and wearer. Needs ``opensourceleg`` (the README's install adds it)."""
