"""The classical factor graph: builder, configuration and smoothers."""
