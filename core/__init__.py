"""Displacement interpolation library: numpy/scipy only, never imports bpy."""
