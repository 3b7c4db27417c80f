"""mimic: teach an industrial robot a throwing skill from motion-capture demonstrations."""

__version__ = "0.1.0"
