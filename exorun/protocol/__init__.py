"""exorun.protocol"""
