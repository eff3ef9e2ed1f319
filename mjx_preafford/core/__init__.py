"""What every layer shares: errors, package versions, caches, device placement, the quiet MJX
import, small statistics and the command-line shell."""
