"""Figures drawn with matplotlib, in-process or in a figure process of their own."""
