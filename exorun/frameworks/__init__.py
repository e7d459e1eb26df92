"""exorun.frameworks"""
