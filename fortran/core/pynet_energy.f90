!> The energies of one state of the net, the terms of its energy budget
!> (docs/output.md): kept apart from the model so that what reads them (the
!> budget watch, the writer) does not depend on the model.
module pynet_energy
   use pynet_kinds, only : dp
   implicit none
   private
   public :: energy_type

   !> energies of one state [J]
   type :: energy_type
      !> kinetic, relative to the frame
      real(dp) :: kinetic = 0.0_dp
      !> elastic, stored in taut elements
      real(dp) :: elastic = 0.0_dp
      !> gravitational potential (ground: -m g.r; orbit: the tidal potential of the frame)
      real(dp) :: gravity = 0.0_dp
      !> dissipated by damping since t = 0
      real(dp) :: damping = 0.0_dp
      !> work done by air on the system since t = 0
      real(dp) :: air = 0.0_dp
      !> kinetic energy given to nodes released by triggers since t = 0 (the launch's input)
      real(dp) :: input = 0.0_dp
      !> work done by the time dependence of the orbit frame's tidal field since t = 0
      real(dp) :: frame = 0.0_dp
   end type energy_type
end module pynet_energy
