"""exorun.hardware"""
