"""
The asset emulator: a stand-in for a physical gear rig (ROS-free).

``emulator.AssetEmulator`` publishes nothing itself: it returns what a rig's sensors measure
(``core.streams`` asset interface, ``core.geometry.measured_channels``) and the hidden truth.
Its integration (``model``: scipy's DOP853 with located kinks on its own right-hand side) shares
no code with the twin's kernel (``core.integrate``, ``core.stepper``), so agreement between the
two is evidence for both. Imports ``core.params``, ``core.geometry`` and ``core.streams`` only.
"""
