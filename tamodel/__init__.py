"""tamodel: verify fleets of mobile robots on occupancy-grid maps before they are built."""

__version__ = "0.1.0"
