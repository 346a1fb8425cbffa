"""TowCable: reel planning for an aircraft-towed flexible cable that snatches payloads."""

__version__ = "0.1.0"
