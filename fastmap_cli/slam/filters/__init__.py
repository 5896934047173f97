"""The filters over the shared map: the particle filter and its resampling schemes."""
