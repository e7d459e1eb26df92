"""exorun.tracking"""
