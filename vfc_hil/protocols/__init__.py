"""Drive protocols: pure codecs from values to CAN frame bytes and back, no bus, no clock.

Each protocol is one module; the loop talks to drives only through one of them, so another
protocol (MIT mini-cheetah mode, ODrive CANSimple) is one more module here.
"""
