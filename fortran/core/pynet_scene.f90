!> What a scene switches on: which gravity, whether there is air, and the
!> triggers that release held nodes.
module pynet_scene
   use pynet_kinds, only : dp
   use pynet_case_defaults, only : scene_gravity_default, scene_air_density_default, scene_wind_default, &
      & scene_mu_default, scene_orbit_radius_default
   use pynet_error, only : error_type, fatal_error
   use pynet_text, only : real_text, int_text
   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite
   implicit none
   private
   public :: scene_type, trigger_type, validate_scene, validate_triggers, scene_kind_id, unit_vector
   public :: scene_vacuum, scene_ground, scene_orbit
   public :: standard_gravity, earth_mu, default_orbit_radius

   !> no gravity, no air (verification: momentum and energy conserve)
   integer, parameter :: scene_vacuum = 0
   !> uniform gravity and air (airdrop tests)
   integer, parameter :: scene_ground = 1
   !> central gravity relative to a circular reference orbit, no air
   integer, parameter :: scene_orbit = 2

   !> standard acceleration of gravity [m/s^2] (&scene's default gravity is -z of it)
   real(dp), parameter :: standard_gravity = -scene_gravity_default(3)
   !> Earth's gravitational parameter G M_e [m^3/s^2]
   real(dp), parameter :: earth_mu = scene_mu_default
   !> WGS-84 equatorial radius + 500 km [m]
   real(dp), parameter :: default_orbit_radius = scene_orbit_radius_default

   !> the environment of a run; the defaults are &scene's, from the case schema
   type :: scene_type
      !> one of scene_vacuum, scene_ground, scene_orbit
      integer :: kind = scene_vacuum
      !> uniform gravity vector (ground) [m/s^2]
      real(dp) :: gravity(3) = scene_gravity_default
      !> air density (ground); 0 switches air off [kg/m^3]
      real(dp) :: air_density = scene_air_density_default
      !> wind velocity (ground) [m/s]
      real(dp) :: wind(3) = scene_wind_default
      !> gravitational parameter (orbit) [m^3/s^2]
      real(dp) :: mu = earth_mu
      !> radius of the circular reference orbit (orbit) [m]
      real(dp) :: orbit_radius = default_orbit_radius
   end type scene_type

   !> an event: node `node` has moved `distance` along `axis` from its initial
   !> position; it releases the nodes whose hold_group is this trigger's number
   type :: trigger_type
      !> watched node, 1-based
      integer :: node = 0
      !> direction of travel (normalised on use) [-]
      real(dp) :: axis(3) = [0.0_dp, 0.0_dp, 1.0_dp]
      !> distance travelled along axis that fires the trigger [m]
      real(dp) :: distance = 0.0_dp
   end type trigger_type

contains

   !> a direction as a unit vector; scaled by its largest component first, so
   !> that neither tiny nor huge vectors under- or overflow in the norm
   pure function unit_vector(vector) result(unit)
      !> a finite non-zero vector
      real(dp), intent(in) :: vector(3)
      real(dp) :: unit(3)

      unit = vector/maxval(abs(vector))
      unit = unit/sqrt(sum(unit**2))
   end function unit_vector

   !> scene kind from its name; -1 if unknown
   pure function scene_kind_id(name) result(kind)
      !> 'vacuum', 'ground' or 'orbit'
      character(len=*), intent(in) :: name
      integer :: kind

      select case (trim(adjustl(name)))
      case ("vacuum")
         kind = scene_vacuum
      case ("ground")
         kind = scene_ground
      case ("orbit")
         kind = scene_orbit
      case default
         kind = -1
      end select
   end function scene_kind_id

   !> check the scene's parameters against their ranges
   subroutine validate_scene(scene, error)
      !> the scene to check
      type(scene_type), intent(in) :: scene
      !> names the offending parameter
      type(error_type), allocatable, intent(out) :: error

      if (scene%kind < scene_vacuum .or. scene%kind > scene_orbit) then
         call fatal_error(error, "scene: kind must be 'vacuum', 'ground' or 'orbit'"); return
      end if
      if (.not. all(ieee_is_finite(scene%gravity))) then
         call fatal_error(error, "scene: gravity must be finite"); return
      end if
      if (.not. all(ieee_is_finite(scene%wind))) then
         call fatal_error(error, "scene: wind must be finite"); return
      end if
      if (.not. (scene%air_density >= 0.0_dp .and. scene%air_density < 1.0e4_dp)) then
         call fatal_error(error, "scene: air_density must be in [0, 1e4) kg/m^3, got "// &
            & real_text(scene%air_density)); return
      end if
      if (.not. (scene%mu > 0.0_dp .and. ieee_is_finite(scene%mu))) then
         call fatal_error(error, "scene: mu must be > 0 and finite, got "//real_text(scene%mu)); return
      end if
      if (.not. (scene%orbit_radius > 0.0_dp .and. ieee_is_finite(scene%orbit_radius))) then
         call fatal_error(error, "scene: orbit_radius must be > 0 and finite, got "// &
            & real_text(scene%orbit_radius)); return
      end if
   end subroutine validate_scene

   !> check triggers against the node count
   subroutine validate_triggers(triggers, n_node, error)
      !> the triggers to check
      type(trigger_type), intent(in) :: triggers(:)
      !> number of nodes in the mesh
      integer, intent(in) :: n_node
      !> names the offending trigger
      type(error_type), allocatable, intent(out) :: error
      integer :: k

      do k = 1, size(triggers)
         if (triggers(k)%node < 1 .or. triggers(k)%node > n_node) then
            call fatal_error(error, "launch: trigger_node("//int_text(k)//") must be a node in 0 to "// &
               & int_text(n_node - 1)//", got "//int_text(triggers(k)%node - 1)); return
         end if
         if (.not. (maxval(abs(triggers(k)%axis)) > 0.0_dp .and. all(ieee_is_finite(triggers(k)%axis)))) then
            call fatal_error(error, "launch: trigger_axis(:, "//int_text(k)//") must be a finite non-zero vector")
            return
         end if
         if (.not. (triggers(k)%distance > 0.0_dp .and. ieee_is_finite(triggers(k)%distance))) then
            call fatal_error(error, "launch: trigger_distance("//int_text(k)//") must be > 0 and finite, got "// &
               & real_text(triggers(k)%distance)); return
         end if
      end do
   end subroutine validate_triggers
end module pynet_scene
