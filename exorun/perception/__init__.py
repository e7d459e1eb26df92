"""exorun.perception"""
